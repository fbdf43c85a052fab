"""One call from a task to a plan: `plan(problem) -> PlanResult`, through OMPL's SimpleSetup."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .planner import CMGPlanner
from .problem import Problem
from .setup import make_setup
from .trajectory import Trajectory

MAX_TIME_LIMIT = 1e6
"""Seconds; OMPL's timed termination condition overflows near 9.2e9 s and then stops the planner at once."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The trajectory, OMPL's status string, and the explored tree."""

    trajectory: Trajectory
    status: str
    poses: np.ndarray          # (N, 3) tree node poses
    parents: np.ndarray        # (N,) parent index, -1 for the root
    path_indices: tuple[int, ...]
    settings: dict

    def tree_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(poses, parents) of the tree."""
        return self.poses, self.parents


def plan(problem: Problem, *, seed: int = 0, time_limit: float = 60.0, max_nodes: int | None = None,
         **params) -> PlanResult:
    """Plan with CMGPlanner under SimpleSetup; max_nodes defaults to the task file's (else 200)."""
    if not 0 < time_limit <= MAX_TIME_LIMIT:
        raise ValueError(f"time_limit must be > 0 and <= {MAX_TIME_LIMIT:g} s, got {time_limit}")
    ss = make_setup(problem, w_r=params.get("w_r", 1.0))
    if max_nodes is not None:
        params["max_nodes"] = max_nodes
    planner = CMGPlanner(ss.getSpaceInformation(), problem, seed=seed, **params)
    ss.setPlanner(planner)
    status = ss.solve(float(time_limit))
    if planner.search is None:
        raise RuntimeError(f"CMGPlanner failed: {planner.last_error or status}")
    nodes = planner.search.nodes
    poses = np.array([n.q for n in nodes])
    parents = np.array([-1 if n.parent is None else n.parent for n in nodes])
    return PlanResult(planner.trajectory(), str(status), poses, parents,
                      tuple(planner.search.path_indices()), planner.settings())
