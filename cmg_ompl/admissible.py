"""Tasks that cannot start or cannot end: the physical checks a task file must pass after its schema.

- The start must be at rest: the start fingers and the environment hold the object against the plane's load at
  rest (equilibrium.rest_residual). On the table that load is zero, so every pose is at rest.
- The goal region must hold a pose free of penetration: the nominal goal, then a grid over the ellipse (GRID values
  per bounded axis, FREE_GRID over the sampling bounds on each free axis), within the bounds (goal_poses).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from .equilibrium import rest_residual, slack
from .fingers import finger_arrays, initial_fingers
from .mechanics import Physics
from .tolerances import PENETRATION

if TYPE_CHECKING:
    from .problem import Problem

GRID = 5
"""Values per bounded goal axis in the goal-region test: the nominal value and +-1/2, +-1 semi-axis."""

FREE_GRID = 24
"""Values per free (inf-tolerance) goal axis, evenly spaced over the sampling bounds."""


def start_fault(problem: Problem) -> str | None:
    """Why the object cannot rest at the start under its start fingers, or None when it can (always on the table,
    whose load at rest is zero)."""
    physics = Physics.from_problem(problem)
    points, directions = finger_arrays(initial_fingers(problem))
    residual = rest_residual(problem, physics, problem.start, points, directions)
    if residual <= slack(physics):
        return None
    holders = (f"its {len(points)} start finger(s) and the environment cannot hold it against gravity" if len(points)
               else "nothing holds it against gravity (no start fingers, and the environment alone cannot)")
    return f"the object is not at rest at the start: {holders} (best wrench residual {residual:.3g} > " \
           f"{slack(physics):.3g})"


def free_axis_values(problem: Problem, axis: int) -> np.ndarray:
    """FREE_GRID values of a free goal axis, evenly spaced over its sampling bounds and aligned with the goal's
    nominal value (so a box's quarter turns are among them when theta is free)."""
    lo, hi = problem.bounds[axis]
    steps = (problem.goal[axis] - lo + (hi - lo) * np.arange(FREE_GRID) / FREE_GRID) % (hi - lo)
    return lo + steps


def goal_poses(problem: Problem, grid: int = GRID):
    """Goal poses: the nominal goal first, then `grid` values per bounded axis (the nominal value and up to +-1
    semi-axis) times the free_axis_values of each free axis, those in the goal region and the bounds."""
    yield np.asarray(problem.goal, dtype=float)
    axes = []
    for axis, (value, tolerance) in enumerate(zip(problem.goal, problem.goal_tolerance)):
        if np.isfinite(tolerance):
            axes.append(value + tolerance * np.linspace(-1.0, 1.0, grid) if grid > 1 else np.array([value]))
        else:
            axes.append(free_axis_values(problem, axis))
    bounds = np.asarray(problem.bounds, dtype=float)
    for q in itertools.product(*axes):
        q = np.array(q)
        if problem.in_goal(q) and np.all((bounds[:, 0] <= q) & (q <= bounds[:, 1])):
            yield q


def goal_fault(problem: Problem) -> str | None:
    """Why no goal pose is free of penetration, or None when one is."""
    for q in goal_poses(problem):
        if problem.environment.penetration(problem.obj, q) <= PENETRATION:
            return None
    depth = problem.environment.penetration(problem.obj, problem.goal)
    return (f"the goal region holds no pose free of penetration: the goal pose penetrates an obstacle by {depth:.3g} "
            f"(> {PENETRATION:g}), and so does every pose tried across the goal tolerance")
