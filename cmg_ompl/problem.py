"""Task files: the TOML schema and its validation into a `Problem` (loader.py reads the file and checks that the task
can start and end).

A task file is TOML. Every key is listed here; any other key is an error. Numbers may be integers or floats
(booleans are not numbers); ``nan`` is rejected everywhere, ``inf`` only where noted, and every finite number must
lie within ±1e6.

Top level
  ``name``            string, required.
  ``description``     string, optional (default "").
  ``plane``           required: ``"vertical"`` (gravity acts along world -y at the object origin) or
                      ``"tabletop"`` (a horizontal plane; the table's friction resists the motion).
  ``gravity``         number > 0, optional (default 10): the object's weight. Vertical: the force along -y at the
                      object origin. Tabletop: the normal load on the table, which sets the support friction.

``[object]``          the rigid object; its frame origin is the centre of mass.
  ``box``             ``[width, height]``, both > 0: a box centred on the origin with vertices
                      (-w/2, -h/2), (w/2, -h/2), (w/2, h/2), (-w/2, h/2), so edge 0 is the bottom, 1 the right,
                      2 the top and 3 the left side.
  ``vertices``        ``[[x, y], ...]``: a simple polygon in the object frame, either orientation, convex or not.
                      Exactly one of ``box`` and ``vertices``. Edge k joins vertex k and vertex k+1 (mod N).
  ``mu``              number in [0, 100], required: the object-environment friction coefficient.
  ``support_mu``      number in [0, 100], tabletop only, optional (default 0.5): the object-table friction coefficient.
                      An error in a vertical problem, whose Problem.support_mu is 0 (there is no table).

``[fingers]``         the point fingers.
  ``count``           integer in [1, 32], required.
  ``mu``              number in [0, 100], required: the finger-object friction coefficient.
  ``max_normal_force`` number > 0 (``inf`` allowed), optional (default inf): the bound on each finger's normal force.
  ``size``            number >= 0, optional (default 0): the side of the world-axis-aligned square, centred on the
                      contact point, that must stay clear of the environment.
  ``forbidden_edges`` array of distinct object edge indices a finger may not touch, optional (default none);
                      at least one edge must stay allowed.
  ``workspaces``      optional: one world box ``[xmin, ymin, xmax, ymax]`` per finger (min < max) that the finger's
                      contact point must stay in.

``[[obstacles]]``     zero or more fixed obstacles, each with exactly one of
  ``box``             ``[xmin, ymin, xmax, ymax]`` (min < max): a world axis-aligned box, or
  ``vertices``        ``[[x, y], ...]``: a simple polygon in the world frame.

``[start]``
  ``q``               ``[x, y, theta]``, required: inside the bounds (theta wrapped, see ``[bounds]``), not
                      penetrating the obstacles, and at rest:
                      held against gravity by the start fingers and the environment (any pose on the table).
  ``fingers``         ``[[x, y], ...]``, optional (default none): object-frame points of the fingers already on
                      the object at the start, finger k first; each inside an allowed edge (not at a vertex).
``[goal]``
  ``q``               ``[x, y, theta]``, required: inside the bounds (theta wrapped, see ``[bounds]``).
  ``tolerance``       ``[tx, ty, ttheta]``, each > 0 (``inf`` frees the axis), required: the goal region is
                      (dx/tx)^2 + (dy/ty)^2 + (wrap(dtheta)/ttheta)^2 <= 1; it must hold a pose free of
                      penetration.
  ``at_rest``         boolean, optional (default false): the object must end held by the environment alone, as
                      if the fingers let go.

``[bounds]``          the sampling box; each is ``[min, max]`` with min < max.
  ``x``, ``y``        required.
  ``theta``           optional (default [-pi, pi]). Where it spans a full turn (max - min >= 2 pi), a start or goal
                      theta outside it is wrapped into it (3.1416 becomes -3.14159 under the default); otherwise
                      the angle, as written, must lie inside it.

``[planner]``         optional: termination only.
  ``max_nodes``       integer >= 1, optional: the tree-size cap.
  ``time_limit``      number > 0 (seconds), optional.

A faulty file raises `ProblemError` with the message ``"<file>: <key>: <fault>"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cmg_ompl import se2
from cmg_ompl.errors import ProblemError
from cmg_ompl.contacts import Environment
from cmg_ompl.planes import PLANES
from cmg_ompl.polygons import Polygon, aabb_vertices, box_vertices, polygon_problems
from cmg_ompl.keys import (Fault, as_bool, as_int, as_list, as_number, as_points, as_string, as_table, as_vector,
                           check_keys, require)
from cmg_ompl.tolerances import GEOMETRY_EPS

MAX_FRICTION = 100.0
"""Friction coefficients above this are rejected: no material has them, and LPs lose precision on them."""
MAX_FINGERS = 32
DEFAULT_GRAVITY = 10.0
DEFAULT_SUPPORT_MU = 0.5
DEFAULT_THETA_BOUNDS = (-math.pi, math.pi)

_TOP_KEYS = ("name", "description", "plane", "gravity", "object", "fingers", "obstacles", "start", "goal",
             "bounds", "planner")
_OBJECT_KEYS = ("box", "vertices", "mu", "support_mu")
_FINGER_KEYS = ("count", "mu", "max_normal_force", "size", "forbidden_edges", "workspaces")
_SHAPE_KEYS = ("box", "vertices")
_START_KEYS = ("q", "fingers")
_GOAL_KEYS = ("q", "tolerance", "at_rest")
_BOUNDS_KEYS = ("x", "y", "theta")
_PLANNER_KEYS = ("max_nodes", "time_limit")
_AXES = ("x", "y", "theta")


def _readonly(values) -> np.ndarray:
    """A read-only float copy of values."""
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class FingerSpec:
    """The point fingers: how many, their friction, force limit, clearance square and where they may go."""

    count: int
    mu: float
    max_normal_force: float = math.inf
    size: float = 0.0
    forbidden_edges: tuple[int, ...] = ()
    workspaces: tuple[tuple[float, float, float, float], ...] | None = None


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated planning problem; `environment` is built once from the obstacles.

    `support_mu` is 0 for a vertical problem (there is no table). `bounds` has rows x, y, theta of [min, max].
    `goal_tolerance` holds the goal ellipse's semi-axes; inf frees an axis. `goal_at_rest`: the object must end held
    by the environment alone.
    """

    name: str
    description: str
    plane: str
    gravity: float
    obj: Polygon
    mu: float
    support_mu: float
    fingers: FingerSpec
    obstacles: tuple[Polygon, ...]
    start: np.ndarray
    start_fingers: tuple[tuple[int, float, float], ...]
    goal: np.ndarray
    goal_tolerance: np.ndarray
    bounds: np.ndarray
    max_nodes: int | None
    time_limit: float | None
    source: str
    goal_at_rest: bool = False
    environment: Environment = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("start", "goal", "goal_tolerance", "bounds"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "environment", Environment(self.obstacles))

    def goal_distance(self, q: ArrayLike) -> float | np.ndarray:
        """sqrt((dx/tx)^2 + (dy/ty)^2 + (wrap(dtheta)/ttheta)^2) to the goal, free (inf) axes dropped; broadcast
        over leading axes of q (a float for one pose)."""
        delta = np.asarray(q, dtype=float) - self.goal
        delta[..., 2] = se2.wrap_angle(delta[..., 2])
        bounded = np.isfinite(self.goal_tolerance)
        d = np.linalg.norm(delta[..., bounded] / self.goal_tolerance[bounded], axis=-1)
        return float(d) if d.ndim == 0 else d

    def goal_for(self, q: ArrayLike) -> np.ndarray:
        """The goal pose with its free (inf-tolerance) axes taken from q: the point of the goal region the planner
        steers q toward; broadcast over leading axes of q."""
        return np.where(np.isfinite(self.goal_tolerance), self.goal, np.asarray(q, dtype=float))

    def in_goal(self, q: ArrayLike) -> bool | np.ndarray:
        """True when q lies in the goal ellipse (goal_distance <= 1); broadcast like goal_distance."""
        return self.goal_distance(q) <= 1.0


def build_problem(data: dict, source: str) -> Problem:
    """The Problem a parsed task file describes (a dict as tomllib returns it), every key checked against the schema;
    raises ProblemError("<source>: <key>: <fault>"). Whether the task can start and end is the loader's check
    (loader.parse_problem)."""
    try:
        return _build(data, source)
    except Fault as fault:
        raise ProblemError(f"{source}: {fault.key}: {fault.text}") from None


def _build(data: dict, source: str) -> Problem:
    """The Problem described by data, every key validated against the schema."""
    top = as_table(data, "(top level)")
    check_keys(top, "", _TOP_KEYS)
    name = as_string(require(top, "", "name"), "name")
    description = as_string(top.get("description", ""), "description")
    plane = as_string(require(top, "", "plane"), "plane")
    if plane not in PLANES:
        raise Fault("plane", f"unknown plane {plane!r} (expected one of {', '.join(map(repr, PLANES))})")
    gravity = as_number(top.get("gravity", DEFAULT_GRAVITY), "gravity")
    if gravity <= 0.0:
        raise Fault("gravity", f"must be > 0, got {gravity:g}")
    obj, mu, support_mu = _parse_object(as_table(require(top, "", "object"), "object"), plane)
    fingers = _parse_fingers(as_table(require(top, "", "fingers"), "fingers"), len(obj.vertices))
    obstacles = _parse_obstacles(top.get("obstacles", []))
    bounds = _parse_bounds(as_table(require(top, "", "bounds"), "bounds"))
    start, start_fingers = _parse_start(as_table(require(top, "", "start"), "start"), bounds, obj, fingers)
    goal_table = as_table(require(top, "", "goal"), "goal")
    goal, tolerance = _parse_goal(goal_table, bounds)
    at_rest = as_bool(goal_table.get("at_rest", False), "goal.at_rest")
    max_nodes, time_limit = _parse_planner(as_table(top.get("planner", {}), "planner"))
    return Problem(name=name, description=description, plane=plane, gravity=gravity, obj=obj, mu=mu,
                   support_mu=support_mu, fingers=fingers, obstacles=obstacles, start=start,
                   start_fingers=start_fingers, goal=goal,
                   goal_tolerance=tolerance, bounds=bounds, max_nodes=max_nodes, time_limit=time_limit,
                   source=source, goal_at_rest=at_rest)


def _parse_object(table: dict, plane: str) -> tuple[Polygon, float, float]:
    """The object polygon, its environment friction and its support friction (0 when vertical)."""
    check_keys(table, "object", _OBJECT_KEYS)
    polygon = _parse_shape(table, "object", _object_box)
    mu = _friction(require(table, "object", "mu"), "object.mu")
    if PLANES[plane].gravity_in_plane:
        if "support_mu" in table:
            raise Fault("object.support_mu", "only a tabletop problem has support friction (it would be ignored)")
        return polygon, mu, 0.0
    support_mu = _friction(table.get("support_mu", DEFAULT_SUPPORT_MU), "object.support_mu")
    return polygon, mu, support_mu


def _parse_obstacles(value: Any) -> tuple[Polygon, ...]:
    """The obstacle polygons of the ``[[obstacles]]`` array (may be empty)."""
    items = as_list(value, "obstacles")
    obstacles = []
    for index, item in enumerate(items):
        key = f"obstacles[{index}]"
        table = as_table(item, key)
        check_keys(table, key, _SHAPE_KEYS)
        obstacles.append(_parse_shape(table, key, _world_box))
    return tuple(obstacles)


def _parse_shape(table: dict, prefix: str, box_reader) -> Polygon:
    """The polygon given by exactly one of ``box`` (read by box_reader) and ``vertices``."""
    has_box, has_vertices = "box" in table, "vertices" in table
    if has_box == has_vertices:
        which = "both" if has_box else "neither"
        raise Fault(prefix, f"give exactly one of 'box' and 'vertices' (got {which})")
    if has_box:
        return box_reader(table["box"], f"{prefix}.box")
    key = f"{prefix}.vertices"
    return _checked_polygon(as_points(table["vertices"], key), key)


def _object_box(value: Any, key: str) -> Polygon:
    """The centred box of ``[width, height]``."""
    width, height = as_vector(value, key, 2)
    if width <= 0.0 or height <= 0.0:
        raise Fault(key, f"width and height must be > 0, got [{width:g}, {height:g}]")
    return _checked_polygon(box_vertices(width, height), key)


def _world_box(value: Any, key: str) -> Polygon:
    """The world axis-aligned box of ``[xmin, ymin, xmax, ymax]``."""
    xmin, ymin, xmax, ymax = _as_box(value, key)
    return _checked_polygon(aabb_vertices(xmin, ymin, xmax, ymax), key)


def _checked_polygon(vertices: np.ndarray, key: str) -> Polygon:
    """The Polygon of vertices, or the fault polygon_problems finds at key."""
    fault = polygon_problems(vertices)
    if fault is not None:
        raise Fault(key, fault)
    return Polygon(_readonly(vertices))


def _parse_fingers(table: dict, edge_count: int) -> FingerSpec:
    """The finger specification; edge_count is the object's number of edges."""
    check_keys(table, "fingers", _FINGER_KEYS)
    count = as_int(require(table, "fingers", "count"), "fingers.count")
    if not 1 <= count <= MAX_FINGERS:
        raise Fault("fingers.count", f"must be between 1 and {MAX_FINGERS}, got {count}")
    mu = _friction(require(table, "fingers", "mu"), "fingers.mu")
    max_force = as_number(table.get("max_normal_force", math.inf), "fingers.max_normal_force", allow_inf=True)
    if max_force <= 0.0:
        raise Fault("fingers.max_normal_force", f"must be > 0, got {max_force:g}")
    size = as_number(table.get("size", 0.0), "fingers.size")
    if size < 0.0:
        raise Fault("fingers.size", f"must be >= 0, got {size:g}")
    return FingerSpec(
        count=count,
        mu=mu,
        max_normal_force=max_force,
        size=size,
        forbidden_edges=_parse_forbidden(table.get("forbidden_edges", []), edge_count),
        workspaces=_parse_workspaces(table.get("workspaces"), count),
    )


def _parse_forbidden(value: Any, edge_count: int) -> tuple[int, ...]:
    """The sorted forbidden edge indices, each in range, distinct, leaving at least one edge allowed."""
    key = "fingers.forbidden_edges"
    edges = [as_int(item, f"{key}[{i}]") for i, item in enumerate(as_list(value, key))]
    for i, edge in enumerate(edges):
        if not 0 <= edge < edge_count:
            raise Fault(f"{key}[{i}]", f"edge {edge} out of range (the object has edges 0..{edge_count - 1})")
        if edge in edges[:i]:
            raise Fault(f"{key}[{i}]", f"edge {edge} is listed twice")
    if len(edges) == edge_count:
        raise Fault(key, "every edge is forbidden: a finger could touch nothing")
    return tuple(sorted(edges))


def _parse_workspaces(value: Any, count: int) -> tuple[tuple[float, float, float, float], ...] | None:
    """One world box per finger, or None when absent."""
    if value is None:
        return None
    key = "fingers.workspaces"
    items = as_list(value, key)
    if len(items) != count:
        raise Fault(key, f"expected one workspace per finger ({count}), got {len(items)}")
    return tuple(_as_box(item, f"{key}[{i}]") for i, item in enumerate(items))


def _parse_bounds(table: dict) -> np.ndarray:
    """The (3, 2) sampling bounds, rows x, y, theta."""
    check_keys(table, "bounds", _BOUNDS_KEYS)
    rows = []
    for axis in _AXES:
        key = f"bounds.{axis}"
        if axis == "theta" and axis not in table:
            rows.append(DEFAULT_THETA_BOUNDS)
            continue
        low, high = as_vector(require(table, "bounds", axis), key, 2)
        if low >= high:
            raise Fault(key, f"min must be < max, got [{low:g}, {high:g}]")
        rows.append((low, high))
    return np.array(rows)


def _parse_start(table: dict, bounds: np.ndarray, obj: Polygon,
                 fingers: FingerSpec) -> tuple[np.ndarray, tuple[tuple[int, float, float], ...]]:
    """The start pose (inside the bounds) and the fingers already on the object, as (edge, x, y)."""
    check_keys(table, "start", _START_KEYS)
    q = _pose_in_bounds(require(table, "start", "q"), "start.q", bounds)
    points = table.get("fingers", [])
    if not isinstance(points, list):
        raise Fault("start.fingers", f"expected an array of [x, y] points, got {type(points).__name__}")
    if len(points) > fingers.count:
        raise Fault("start.fingers", f"{len(points)} fingers given but fingers.count is {fingers.count}")
    placed = []
    for k, point in enumerate(points):
        key = f"start.fingers[{k}]"
        x, y = as_vector(point, key, 2)
        placed.append((_finger_edge(obj, fingers, np.array([x, y]), key), float(x), float(y)))
    return q, tuple(placed)


def _finger_edge(obj: Polygon, fingers: FingerSpec, point: np.ndarray, key: str) -> int:
    """The one allowed object edge whose interior holds point (object frame)."""
    offsets = point - obj.edge_starts
    along = np.einsum("ij,ij->i", offsets, obj.edge_directions)
    across = np.abs(offsets[:, 0] * obj.edge_directions[:, 1] - offsets[:, 1] * obj.edge_directions[:, 0])
    tol = GEOMETRY_EPS * max(1.0, float(np.abs(obj.vertices).max()))  # on the edge, relative to the object's size
    on = np.flatnonzero((across <= tol) & (along >= -tol) & (along <= obj.edge_lengths + tol))
    if len(on) == 0:
        raise Fault(key, f"point ({point[0]:g}, {point[1]:g}) is not on the object's boundary")
    if len(on) > 1:
        raise Fault(key, f"point ({point[0]:g}, {point[1]:g}) is a vertex: a finger needs an edge's interior")
    edge = int(on[0])
    if edge in fingers.forbidden_edges:
        raise Fault(key, f"point ({point[0]:g}, {point[1]:g}) is on forbidden edge {edge}")
    return edge


def _parse_goal(table: dict, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The goal pose (inside the bounds) and the goal ellipse's semi-axes (> 0, inf frees an axis)."""
    check_keys(table, "goal", _GOAL_KEYS)
    goal = _pose_in_bounds(require(table, "goal", "q"), "goal.q", bounds)
    key = "goal.tolerance"
    tolerance = as_vector(require(table, "goal", "tolerance"), key, 3, allow_inf=True)
    for axis, value in zip(_AXES, tolerance):
        if value <= 0.0:
            raise Fault(key, f"the {axis} tolerance must be > 0, got {value:g}")
    return goal, tolerance


def spans_full_turn(bounds: np.ndarray) -> bool:
    """Whether the theta bounds (row 2) span a full turn, so that every angle has a value inside them."""
    low, high = bounds[2]
    return high - low >= 2.0 * math.pi


def _pose_in_bounds(value: Any, key: str, bounds: np.ndarray) -> np.ndarray:
    """A pose [x, y, theta] inside the bounds: theta outside bounds that span a full turn is wrapped into them
    (low + (theta - low) mod 2 pi); any other component must lie inside as written."""
    pose = np.array(as_vector(value, key, 3), dtype=float)
    low, high = bounds[2]
    if spans_full_turn(bounds) and not low <= pose[2] <= high:
        pose[2] = low + (pose[2] - low) % (2.0 * math.pi)
    for axis, component, (low, high) in zip(_AXES, pose, bounds):
        if low <= component <= high:
            continue
        widen = ("; widen bounds.theta to include it (bounds of a full turn, such as the default [-pi, pi], wrap "
                 "every angle into them)" if axis == "theta" else "")
        raise Fault(key, f"{axis} = {component:g} is outside bounds.{axis} = [{low:g}, {high:g}]{widen}")
    return pose


def _parse_planner(table: dict) -> tuple[int | None, float | None]:
    """The termination settings (max_nodes, time_limit), None when absent."""
    check_keys(table, "planner", _PLANNER_KEYS)
    max_nodes = None
    if "max_nodes" in table:
        max_nodes = as_int(table["max_nodes"], "planner.max_nodes")
        if max_nodes < 1:
            raise Fault("planner.max_nodes", f"must be >= 1, got {max_nodes}")
    time_limit = None
    if "time_limit" in table:
        time_limit = as_number(table["time_limit"], "planner.time_limit")
        if time_limit <= 0.0:
            raise Fault("planner.time_limit", f"must be > 0, got {time_limit:g}")
    return max_nodes, time_limit


def _friction(value: Any, key: str) -> float:
    """A friction coefficient: a number in [0, MAX_FRICTION]."""
    mu = as_number(value, key)
    if not 0.0 <= mu <= MAX_FRICTION:
        raise Fault(key, f"friction must be in [0, {MAX_FRICTION:g}], got {mu:g}")
    return mu


def _as_box(value: Any, key: str) -> tuple[float, float, float, float]:
    """A world box [xmin, ymin, xmax, ymax] with min < max on both axes."""
    xmin, ymin, xmax, ymax = (float(v) for v in as_vector(value, key, 4))
    if xmin >= xmax or ymin >= ymax:
        raise Fault(key, f"need xmin < xmax and ymin < ymax, got [{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]")
    return xmin, ymin, xmax, ymax


