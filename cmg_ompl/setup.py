"""OMPL at the edge: an `og.SimpleSetup` for a `Problem` that CMGPlanner and OMPL's own planners share."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from ompl import base as ob
from ompl import geometric as og

from .goals import GoalRegion, with_goal
from .problem import Problem
from .settings import Settings
from .tolerances import PENETRATION

GOAL_SAMPLES = 1000
"""Goal states a planner may draw: BIT* draws them all before planning, so an unbounded count hangs it."""

GOAL_TRIES = 100
"""Poses drawn from the goal ellipse per goal sample before the least violating one is taken instead of a valid one."""

GOAL_TARGETS = 100
"""Goal states CMGPlanner draws from a sampleable ProblemDefinition goal to steer toward (at most its
maxSampleCount)."""

_CELL_SIZE = 0.2
"""The projection's cell side, one step h of the planner (in x, y and w_r theta)."""
_GOAL_EPS = 1e-12
"""OMPL's goal threshold on distanceGoal, which is 0 inside the ellipse: any pose in the region satisfies it."""


def pose_of(state: ob.State) -> np.ndarray:
    """(x, y, theta) of an SE2 state, copied."""
    return np.array([state.getX(), state.getY(), state.getYaw()])


def set_pose(state: ob.State, q: ArrayLike) -> None:
    """Write (x, y, theta) into an SE2 state."""
    state.setX(float(q[0]))
    state.setY(float(q[1]))
    state.setYaw(float(q[2]))


class PoseProjection(ob.ProjectionEvaluator):
    """The default projection (x, y, w_r theta) with 0.2 cells, for KPIECE1 and other projection planners."""

    def __init__(self, space, w_r: float):
        super().__init__(space)
        self.w_r = w_r
        self.inferCellSizes()
        for i in range(3):
            self.setCellSizes(i, _CELL_SIZE)

    def getDimension(self) -> int:
        return 3

    def project(self, state: ob.State, out: np.ndarray) -> None:
        out[0] = state.getX()
        out[1] = state.getY()
        out[2] = self.w_r * state.getYaw()


class EllipseGoal(ob.GoalSampleableRegion):
    """The task's goal ellipse; distanceGoal is the ellipse norm beyond 1 (0 inside the region); sampleGoal draws
    valid poses (sample_valid_goal_pose) from its own Generator, seeded by `seed`."""

    def __init__(self, si, problem: Problem, seed: int = 0):
        super().__init__(si)
        self.problem = problem
        self.setThreshold(_GOAL_EPS)
        self._rng = np.random.default_rng(seed)

    def distanceGoal(self, state: ob.State) -> float:
        return max(0.0, self.problem.goal_distance(pose_of(state)) - 1.0)

    def sampleGoal(self, state: ob.State) -> None:
        set_pose(state, sample_valid_goal_pose(self.problem, self._rng))

    def maxSampleCount(self) -> int:
        return GOAL_SAMPLES


def sample_goal_pose(problem: Problem, rng: np.random.Generator) -> np.ndarray:
    """A pose uniform in the goal ellipse, free axes drawn from the bounds, clipped to the bounds."""
    tolerance = np.asarray(problem.goal_tolerance, dtype=float)
    bounds = np.asarray(problem.bounds, dtype=float)
    finite = np.isfinite(tolerance)
    direction = rng.normal(size=int(finite.sum()))
    radius = rng.random() ** (1.0 / max(1, finite.sum()))
    q = rng.uniform(bounds[:, 0], bounds[:, 1])
    if finite.any():
        offset = direction / np.linalg.norm(direction) * radius * tolerance[finite]
        q[finite] = np.asarray(problem.goal, dtype=float)[finite] + offset
    return np.clip(q, bounds[:, 0], bounds[:, 1])


def violation(problem: Problem, q: ArrayLike) -> float:
    """How far pose q is from valid: inf when theta leaves the task's range (unless it spans a full turn), else
    the penetration depth; q is valid iff violation(q) <= PENETRATION (the setup's validity checker)."""
    low, high = problem.bounds[2].tolist()
    if high - low < 2.0 * math.pi and not low <= float(q[2]) <= high:
        return math.inf
    return float(problem.environment.penetration(problem.obj, q))


def sample_valid_goal_pose(problem: Problem, rng: np.random.Generator, tries: int = GOAL_TRIES) -> np.ndarray:
    """The first valid pose of up to `tries` (>= 1) draws of sample_goal_pose, or, when none is valid, the draw of least
    violation (the first of equals)."""
    best, least = None, math.inf
    for _ in range(tries):
        q = sample_goal_pose(problem, rng)
        amount = violation(problem, q)
        if amount <= PENETRATION:
            return q
        if best is None or amount < least:
            best, least = q, amount
    return best


def planning_problem(problem: Problem, goal: ob.Goal, si: ob.SpaceInformation) -> Problem:
    """The problem CMGPlanner plans: the task itself under its own EllipseGoal, else the task with the
    ProblemDefinition's goal in place of its ellipse (goals.with_goal over goal_region)."""
    if isinstance(goal, EllipseGoal) and goal.problem is problem:
        return problem
    return with_goal(problem, goal_region(goal, si))


def goal_region(goal: ob.Goal, si: ob.SpaceInformation) -> GoalRegion:
    """An OMPL goal as a GoalRegion: its isSatisfied, its distanceGoal and threshold (a goal that is no GoalRegion:
    distance 0 where satisfied, else inf) and, if it is sampleable, up to GOAL_TARGETS of its samples."""
    state = si.allocState()

    def at(q) -> ob.State:
        set_pose(state, q)
        return state

    def satisfied(q) -> bool:
        return bool(goal.isSatisfied(at(q)))

    region = isinstance(goal, ob.GoalRegion)

    def distance(q) -> float:
        if region:
            return float(goal.distanceGoal(at(q)))
        return 0.0 if satisfied(q) else math.inf

    targets = []
    if isinstance(goal, ob.GoalSampleableRegion):
        for _ in range(min(GOAL_TARGETS, goal.maxSampleCount())):
            goal.sampleGoal(state)
            targets.append(pose_of(state))
    threshold = float(goal.getThreshold()) if region else 0.0
    weight = si.getStateSpace().getSubspaceWeight(1)
    return GoalRegion(satisfied, distance, threshold, np.array(targets, dtype=float).reshape(-1, 3), weight)


def make_space(problem: Problem, w_r: float = Settings.w_r) -> ob.SE2StateSpace:
    """The SE(2) space over the problem's x, y bounds, SO(2) weighted by w_r, with the pose projection."""
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    for axis in range(2):
        bounds.setLow(axis, float(problem.bounds[axis][0]))
        bounds.setHigh(axis, float(problem.bounds[axis][1]))
    space.setBounds(bounds)
    space.setSubspaceWeight(1, w_r)
    space.registerDefaultProjection(PoseProjection(space, w_r))
    return space


def make_setup(problem: Problem, w_r: float = Settings.w_r, seed: int = 0) -> og.SimpleSetup:
    """SimpleSetup: the problem's SE(2) space, a validity checker (penetration <= PENETRATION), the goal
    ellipse, the start state and the default (x, y, w_r theta) projection."""
    space = make_space(problem, w_r)
    ss = og.SimpleSetup(space)

    def valid(state: ob.State) -> bool:
        return violation(problem, pose_of(state)) <= PENETRATION

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.01)
    start = si.allocState()
    set_pose(start, problem.start)
    ss.setStartState(start)
    ss.setGoal(EllipseGoal(si, problem, seed))
    return ss
