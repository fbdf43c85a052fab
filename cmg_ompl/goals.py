"""Planning to a goal other than the task's ellipse (OMPL's convention: a planner plans to its ProblemDefinition's
goal), free of OMPL: a `GoalRegion` given as functions of a pose, and `with_goal(problem, region)`, the task with
that goal region in place of its ellipse.

The search, its goal test and the simplifier read a problem's goal only through `goal_distance`, `in_goal` and
`goal_for`, so the task with another goal is a `GoalProblem` overriding those three: `in_goal` is the region's
test; `goal_distance` is the region's distance scaled so that 1 is the threshold (d / threshold; 1 + d for a zero
threshold), as the ellipse norm is 1 on the ellipse; `goal_for(q)`, the pose a goal sample steers q toward, is the
region's target nearest q (eq. 8 metric), or q itself when the region offers no targets (it cannot be sampled).
The task's rest requirements still apply on top: a node reaches the goal only where the object can stay, and with
the task's `at_rest` there, held by the environment alone.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .problem import Problem


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """A goal region: `satisfied(q)` (the goal test), `distance(q)` >= 0 (OMPL's distanceGoal: satisfied where it
    is <= `threshold`), and `targets`, poses (k, 3) in the region to steer toward (k may be 0); w_r weighs rotation
    in the nearest-target metric."""

    satisfied: Callable[[np.ndarray], bool]
    distance: Callable[[np.ndarray], float]
    threshold: float
    targets: np.ndarray
    w_r: float

    def scaled_distance(self, q: np.ndarray) -> float:
        """distance / threshold (1 + distance for a zero threshold): 1 at the threshold, like the ellipse norm."""
        d = float(self.distance(q))
        return d / self.threshold if self.threshold > 0 else 1.0 + d


def _each(q: ArrayLike, function: Callable[[np.ndarray], float | bool], dtype) -> float | bool | np.ndarray:
    """function of one pose, broadcast over the leading axes of q."""
    poses = np.asarray(q, dtype=float)
    if poses.ndim == 1:
        return function(poses)
    values = [function(p) for p in poses.reshape(-1, 3)]
    return np.array(values, dtype=dtype).reshape(poses.shape[:-1])


@dataclass(frozen=True, eq=False)
class GoalProblem(Problem):
    """The task with `region` as its goal (module docstring); everything else, the rest requirements included, is
    the task's."""

    region: GoalRegion | None = None

    def goal_distance(self, q: ArrayLike) -> float | np.ndarray:
        return _each(q, self.region.scaled_distance, float)

    def in_goal(self, q: ArrayLike) -> bool | np.ndarray:
        return _each(q, lambda p: bool(self.region.satisfied(p)), bool)

    def goal_for(self, q: ArrayLike) -> np.ndarray:
        targets = self.region.targets
        poses = np.asarray(q, dtype=float)
        if len(targets) == 0:
            return poses.copy()
        nearest = [targets[int(np.argmin(se2.distance(targets, p, self.region.w_r)))] for p in poses.reshape(-1, 3)]
        return np.array(nearest).reshape(poses.shape)


def with_goal(problem: Problem, region: GoalRegion) -> GoalProblem:
    """The problem with the goal region in place of its goal ellipse; its `goal` pose is the target nearest the
    start (the task's goal pose when the region has no targets)."""
    values = {f.name: getattr(problem, f.name) for f in fields(Problem) if f.init}
    if len(region.targets):
        values["goal"] = region.targets[int(np.argmin(se2.distance(region.targets, problem.start, region.w_r)))]
    return GoalProblem(**values, region=region)
