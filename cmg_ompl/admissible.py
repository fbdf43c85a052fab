"""Tasks that cannot start or cannot end: the physical checks a task file must pass after its schema (run by
loader.parse_problem).

- The start must not penetrate the obstacles deeper than PENETRATION.
- The start must be at rest: the start fingers and the environment hold the object against the plane's load at
  rest (equilibrium.rest_residual). On the table that load is zero, so every pose is at rest.
- The goal region must hold a pose free of penetration: the nominal goal, then a grid over the ellipse (GRID values
  per bounded axis, FREE_GRID over the sampling bounds on each free axis), within the bounds (goal_poses).
- A goal at rest in the vertical plane needs the environment to hold the object, hence a pose of the goal region
  within contact distance of it; `rest_fault` refuses a goal region that provably has none (goal_reach).

`origin_note` is no fault but a warning: an object frame origin (the centre of mass) far from the polygon's centroid
is more often a polygon written in the wrong frame than a weighted object.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np
import shapely

from .equilibrium import rest_residual, slack
from .fingers import finger_arrays, initial_fingers
from .mechanics import Physics
from .planes import PLANES
from .tolerances import CONTACT_DISTANCE, PENETRATION

if TYPE_CHECKING:
    from .problem import Problem

GRID = 5
"""Values per bounded goal axis in the goal-region test: the nominal value and +-1/2, +-1 semi-axis."""

FREE_GRID = 24
"""Values per free (inf-tolerance) goal axis, evenly spaced over the sampling bounds."""

ORIGIN_OFFSET = 0.25
"""origin_note speaks when the origin is further than this fraction of the polygon's radius (its farthest vertex
from the centroid) from the centroid: a box's origin at a corner is 1, at the middle of a side about 0.7 or less."""


def clearance_fault(problem: Problem) -> str | None:
    """Why the start pose is not clear (it penetrates the obstacles deeper than PENETRATION), or None when it is."""
    depth = problem.environment.penetration(problem.obj, problem.start)
    if depth > PENETRATION:
        return f"the object penetrates an obstacle by {depth:.3g} (> {PENETRATION:g})"
    return None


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
        if not problem.environment.penetrates(problem.obj, q, PENETRATION):
            return None
    depth = problem.environment.penetration(problem.obj, problem.goal)
    return (f"the goal region holds no pose free of penetration: the goal pose penetrates an obstacle by {depth:.3g} "
            f"(> {PENETRATION:g}), and so does every pose tried across the goal tolerance")


def goal_reach(problem: Problem) -> tuple[np.ndarray, float]:
    """A pose c and a length R such that no point of the object moves more than R between pose c and any pose of the
    goal region within the bounds: c is the goal with each free axis at the middle of its bounds, and
    R = hypot(a_x, a_y) + r min(a_theta, 2), with a the goal's semi-axes (a free axis: half its bounds' span) and r the
    object's farthest vertex from its origin (a turn by d moves a point at distance r by 2 r |sin(d/2)| <= r min(|d|,
    2))."""
    free = ~np.isfinite(problem.goal_tolerance)
    centre = np.where(free, problem.bounds.mean(axis=1), problem.goal)
    semi_axes = np.where(free, (problem.bounds[:, 1] - problem.bounds[:, 0]) / 2.0, problem.goal_tolerance)
    radius = float(np.hypot(*problem.obj.vertices.T).max())
    return centre, float(np.hypot(semi_axes[0], semi_axes[1]) + radius * min(semi_axes[2], 2.0))


def rest_fault(problem: Problem) -> str | None:
    """Why the object cannot end at rest (goal at_rest, vertical plane) in the goal region, when no pose of it comes
    within CONTACT_DISTANCE of the environment (goal_reach); None when one may."""
    if not problem.goal_at_rest or not PLANES[problem.plane].gravity_in_plane:
        return None
    if not problem.obstacles:
        return "there are no obstacles for the object to rest on"
    centre, reach = goal_reach(problem)
    posed = shapely.Polygon(problem.obj.posed(centre))
    gap = float(shapely.distance(posed, [shapely.Polygon(o.vertices) for o in problem.obstacles]).min()) - reach
    if gap <= CONTACT_DISTANCE:
        return None
    return (f"no pose of the goal region comes within contact distance ({CONTACT_DISTANCE:g}) of the "
            f"environment (every one is at least {gap:.3g} from it), so nothing but the fingers could hold the object "
            f"there; move the goal onto a support or drop at_rest")


def origin_note(problem: Problem) -> str | None:
    """A warning when the object frame origin (the centre of mass) lies far from the polygon's centroid (further
    than ORIGIN_OFFSET of the polygon's radius about it); None otherwise."""
    outline = shapely.Polygon(problem.obj.vertices)
    centroid = np.array(outline.centroid.coords[0])
    radius = float(np.hypot(*(problem.obj.vertices - centroid).T).max())
    offset = float(np.hypot(*centroid))
    if offset <= ORIGIN_OFFSET * radius:
        return None
    return (f"the object's origin, its centre of mass, is {offset:.3g} from the polygon's centroid "
            f"({centroid[0]:.3g}, {centroid[1]:.3g}), {offset / radius:.0%} of its radius; if that is not meant, "
            f"give the vertices relative to the centre of mass")
