"""OMPL at the edge: an `og.SimpleSetup` for a `Problem` that CMGPlanner and OMPL's own planners share."""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .problem import Problem
from .settings import Settings
from .tolerances import PENETRATION

GOAL_SAMPLES = 1000
"""Goal states a planner may draw: BIT* draws them all before planning, so an unbounded count hangs it."""

_CELL_SIZE = 0.2
_GOAL_EPS = 1e-12


def pose_of(state) -> np.ndarray:
    """(x, y, theta) of an SE2 state, copied."""
    return np.array([state.getX(), state.getY(), state.getYaw()])


def set_pose(state, q) -> None:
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

    def project(self, state, out) -> None:
        out[0] = state.getX()
        out[1] = state.getY()
        out[2] = self.w_r * state.getYaw()


class EllipseGoal(ob.GoalSampleableRegion):
    """The task's goal ellipse; distanceGoal is the ellipse norm beyond 1 (0 inside the region)."""

    def __init__(self, si, problem: Problem, seed: int = 0):
        super().__init__(si)
        self.problem = problem
        self.setThreshold(_GOAL_EPS)
        self._rng = np.random.default_rng(seed)

    def distanceGoal(self, state) -> float:
        return max(0.0, self.problem.goal_distance(pose_of(state)) - 1.0)

    def sampleGoal(self, state) -> None:
        set_pose(state, sample_goal_pose(self.problem, self._rng))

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
    env, obj = problem.environment, problem.obj
    theta_low, theta_high = (float(b) for b in problem.bounds[2])
    full_turn = theta_high - theta_low >= 2.0 * math.pi

    def valid(state) -> bool:
        q = pose_of(state)
        in_range = full_turn or theta_low <= q[2] <= theta_high
        return bool(in_range and env.penetration(obj, q) <= PENETRATION)

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.01)
    start = si.allocState()
    set_pose(start, problem.start)
    ss.setStartState(start)
    ss.setGoal(EllipseGoal(si, problem, seed))
    return ss
