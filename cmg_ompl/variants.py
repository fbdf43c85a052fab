"""Variants of a task: the same task with its geometry or its physics changed, to test a planner on tasks nobody
tuned it for.

A variant is a transformed task-file dict (as tomllib reads it), validated by `parse_problem` like any task file: a
variant whose start is not at rest or whose goal region holds no free pose is dropped with that reason. Families:

- ``mirrored``: the scene mirrored left-right (x -> -x, theta -> -theta).
- ``world-scaled``: every length scaled by s about the origin (object, obstacles, poses, tolerances, bounds,
  finger squares and workspaces); weights and forces unchanged.
- ``object-scaled``: the object alone scaled by s about its origin, each pose re-seated so that the object's lowest
  point stays where it was (y + (s - 1) d, d the depth of the lowest vertex below the origin at that pose's theta;
  d = 0 on the table plane).
- ``shifted``: the whole scene translated.
- ``widths`` / ``heights``: the world's x (gap widths) or y (obstacle heights) coordinates scaled by f, the object
  unchanged; under ``heights`` each pose's lowest point moves with the world.
- ``point-finger``: finger squares of size 0.
- ``force-limit``: the finger force limit scaled by f (tasks whose limit is finite).
- ``friction``: the object-environment (and table) friction scaled by f; ``finger-friction`` the finger's.
- ``maze`` (the puck_maze example, rebuilt by `serpentine`): more blocks to go round (more turns), or narrower
  corridors between them.
- ``rolling`` (the star_roll example, rebuilt by `star`): a star of more points, or weaker fingers.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import ProblemError
from .planes import PLANES
from .loader import parse_problem
from .problem import Problem

Task = dict[str, Any]


@dataclass(frozen=True)
class Variant:
    """A named variant of a task: its family, its task dict, and the Problem it validates to (None when dropped,
    with the reason)."""

    family: str
    name: str
    task: Task
    problem: Problem | None
    reason: str | None = None


def _object_vertices(task: Task) -> np.ndarray:
    """The object's vertices in its frame, from `box` or `vertices`."""
    obj = task["object"]
    if "box" in obj:
        w, h = obj["box"]
        return np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    return np.array(obj["vertices"], dtype=float)


def _depth(task: Task, theta: float) -> float:
    """How far the object's lowest vertex lies below its origin at orientation theta; 0 on the table plane, where
    nothing rests on anything below it."""
    plane = PLANES.get(task.get("plane"))
    if plane is None or not plane.gravity_in_plane:
        return 0.0
    vertices = _object_vertices(task)
    return float(-(math.sin(theta) * vertices[:, 0] + math.cos(theta) * vertices[:, 1]).min())


def _map_boxes(task: Task, fx: Callable[[float], float], fy: Callable[[float], float]) -> None:
    """Apply monotone or reversing maps to every world box and polygon (obstacles, workspaces)."""
    def box(b: Sequence[float]):
        xs, ys = sorted((fx(b[0]), fx(b[2]))), sorted((fy(b[1]), fy(b[3])))
        return [xs[0], ys[0], xs[1], ys[1]]
    for obstacle in task.get("obstacles", []):
        if "box" in obstacle:
            obstacle["box"] = box(obstacle["box"])
        else:
            obstacle["vertices"] = [[fx(x), fy(y)] for x, y in obstacle["vertices"]]
    fingers = task["fingers"]
    if "workspaces" in fingers:
        fingers["workspaces"] = [box(b) for b in fingers["workspaces"]]
    bounds = task["bounds"]
    bounds["x"] = sorted((fx(bounds["x"][0]), fx(bounds["x"][1])))
    bounds["y"] = sorted((fy(bounds["y"][0]), fy(bounds["y"][1])))


def _map_poses(task: Task, pose: Callable[[list[float]], list[float]]) -> None:
    for key in ("start", "goal"):
        task[key]["q"] = pose(task[key]["q"])


def mirrored(task: Task) -> Task:
    """x -> -x, theta -> -theta; a box's left and right edges (3 and 1) swap places."""
    out = copy.deepcopy(task)
    _map_boxes(out, lambda x: -x, lambda y: y)
    _map_poses(out, lambda q: [-q[0], q[1], -q[2]])
    obj, fingers = out["object"], out["fingers"]
    if "vertices" in obj:
        obj["vertices"] = [[-x, y] for x, y in obj["vertices"]]
    elif "forbidden_edges" in fingers:
        fingers["forbidden_edges"] = sorted({1: 3, 3: 1}.get(e, e) for e in fingers["forbidden_edges"])
    if "fingers" in out["start"]:
        out["start"]["fingers"] = [[-x, y] for x, y in out["start"]["fingers"]]
    if "theta" in out["bounds"]:
        lo, hi = out["bounds"]["theta"]
        out["bounds"]["theta"] = [-hi, -lo]
    return out


def _scale_object(obj: dict, s: float) -> None:
    if "box" in obj:
        obj["box"] = [s * v for v in obj["box"]]
    else:
        obj["vertices"] = [[s * x, s * y] for x, y in obj["vertices"]]


def world_scaled(task: Task, s: float) -> Task:
    """Every length times s."""
    out = copy.deepcopy(task)
    _map_boxes(out, lambda x: s * x, lambda y: s * y)
    _map_poses(out, lambda q: [s * q[0], s * q[1], q[2]])
    _scale_object(out["object"], s)
    tolerance = out["goal"]["tolerance"]
    out["goal"]["tolerance"] = [s * tolerance[0], s * tolerance[1], tolerance[2]]
    if "fingers" in out["start"]:
        out["start"]["fingers"] = [[s * x, s * y] for x, y in out["start"]["fingers"]]
    if "size" in out["fingers"]:
        out["fingers"]["size"] *= s
    return out


def object_scaled(task: Task, s: float) -> Task:
    """The object times s about its origin, each pose re-seated on its lowest point."""
    out = copy.deepcopy(task)
    _scale_object(out["object"], s)
    _map_poses(out, lambda q: [q[0], q[1] + (s - 1.0) * _depth(task, q[2]), q[2]])
    if "fingers" in out["start"]:
        out["start"]["fingers"] = [[s * x, s * y] for x, y in out["start"]["fingers"]]
    return out


def shifted(task: Task, dx: float, dy: float) -> Task:
    """The whole scene translated by (dx, dy)."""
    out = copy.deepcopy(task)
    _map_boxes(out, lambda x: x + dx, lambda y: y + dy)
    _map_poses(out, lambda q: [q[0] + dx, q[1] + dy, q[2]])
    return out


def widths(task: Task, f: float) -> Task:
    """World x coordinates times f (gaps wider or narrower), the object unchanged."""
    out = copy.deepcopy(task)
    _map_boxes(out, lambda x: f * x, lambda y: y)
    _map_poses(out, lambda q: [f * q[0], q[1], q[2]])
    return out


def heights(task: Task, f: float) -> Task:
    """World y coordinates times f (obstacles taller or lower), the object unchanged; each pose's lowest point
    moves with the world."""
    out = copy.deepcopy(task)
    _map_boxes(out, lambda x: x, lambda y: f * y)

    def pose(q: ArrayLike):
        d = _depth(task, q[2])
        return [q[0], f * (q[1] - d) + d, q[2]]
    _map_poses(out, pose)
    return out


def with_key(task: Task, table: str, key: str, f: Callable[[float], float]) -> Task | None:
    """task with table.key mapped by f, or None when the key is absent or infinite."""
    value = task[table].get(key)
    if value is None or not math.isfinite(value):
        return None
    out = copy.deepcopy(task)
    out[table][key] = f(value)
    return out


def friction(task: Task, f: float) -> Task:
    """Object-environment friction (and the table's, where set) times f."""
    out = with_key(task, "object", "mu", lambda mu: f * mu)
    return with_key(out, "object", "support_mu", lambda mu: f * mu) or out


def serpentine(task: Task, blocks: int, corridor: float) -> Task:
    """The puck maze with `blocks` blocks 1.2 wide, 3 high, standing alternately on the floor and hanging from the
    ceiling of a pen 4 high, `corridor` apart (the first 1.0 from the left wall, the last `corridor` from the right);
    the start in the first corridor, the goal at the far end of the last (at the bottom behind a floor block, at the
    top behind a ceiling block). Object, fingers and friction are the task's."""
    out = copy.deepcopy(task)
    lefts = [1.0 + k * (1.2 + corridor) for k in range(blocks)]
    width = lefts[-1] + 1.2 + corridor
    walls = [[-1.0, -1.0, width + 1.0, 0.0], [-1.0, 4.0, width + 1.0, 5.0], [-1.0, 0.0, 0.0, 4.0],
             [width, 0.0, width + 1.0, 4.0]]
    stands = [[x, 0.0, x + 1.2, 3.0] if k % 2 == 0 else [x, 1.0, x + 1.2, 4.0] for k, x in enumerate(lefts)]
    out["obstacles"] = [{"box": box} for box in walls + stands]
    out["start"]["q"] = [0.5, 0.5, 0.0]
    out["goal"]["q"] = [width - corridor / 2, 0.5 if blocks % 2 else 3.5, 0.0]
    out["bounds"] = {"x": [0.0, width], "y": [0.0, 4.0]}
    return out


def star(task: Task, points: int, rolls: int) -> Task:
    """A star of `points` points at radius R, its inner corners at r (R and r the task's), standing on two points
    on the floor at x = 0 and rolled `rolls` points along it: the goal lies rolls * 2 R sin(pi / points) further
    along, at the same height R cos(pi / points) (vertices rounded to 1e-4), angle free. Fingers, friction and the
    rest are the task's."""
    out = copy.deepcopy(task)
    radii = np.hypot(*_object_vertices(task).T)
    big, small = float(radii.max()), float(radii.min())
    angles = -math.pi / 2 + math.pi / points + np.arange(2 * points) * math.pi / points
    lengths = np.where(np.arange(2 * points) % 2 == 0, big, small)
    vertices = np.round(np.column_stack([lengths * np.cos(angles), lengths * np.sin(angles)]), 4) + 0.0
    out["object"] = {**out["object"], "vertices": vertices.tolist()}
    out["object"].pop("box", None)
    height = float(-vertices[:, 1].min())
    out["start"]["q"] = [0.0, height, 0.0]
    out["goal"]["q"] = [round(rolls * 2.0 * big * math.sin(math.pi / points), 4), height, 0.0]
    return out


def _maze(task: Task) -> Iterator[tuple[str, Task | None]]:
    if task["name"] != "puck_maze":
        return
    yield from ((f"maze {n} blocks", serpentine(task, n, 0.8)) for n in (4, 5))
    yield from ((f"maze corridors {w:g}", serpentine(task, 3, w)) for w in (0.6, 0.45))


def _rolling(task: Task) -> Iterator[tuple[str, Task | None]]:
    if task["name"] != "star_roll":
        return
    points = len(task["object"]["vertices"]) // 2
    spacing = 2.0 * float(np.hypot(*_object_vertices(task).T).max()) * math.sin(math.pi / points)
    rolls = round((task["goal"]["q"][0] - task["start"]["q"][0]) / spacing)
    yield from ((f"star of {n} points", star(task, n, rolls)) for n in (7, 8))
    yield from ((f"fingers x{f:g}", with_key(task, "fingers", "max_normal_force", lambda v, f=f: f * v))
                for f in (0.9, 0.8))


FAMILIES: dict[str, Callable[[Task], Iterator[tuple[str, Task | None]]]] = {
    "mirrored": lambda t: iter([("mirrored", mirrored(t))]),
    "world-scaled": lambda t: ((f"world x{s:g}", world_scaled(t, s)) for s in (0.7, 1.5)),
    "object-scaled": lambda t: ((f"object x{s:g}", object_scaled(t, s)) for s in (0.7, 1.5)),
    "shifted": lambda t: iter([("shifted (+1.3, -0.7)", shifted(t, 1.3, -0.7))]),
    "widths": lambda t: ((f"widths x{f:g}", widths(t, f)) for f in (0.8, 1.25)),
    "heights": lambda t: ((f"heights x{f:g}", heights(t, f)) for f in (0.8, 1.25)),
    "point-finger": lambda t: iter([("finger size 0", with_key(t, "fingers", "size", lambda _: 0.0))]),
    "force-limit": lambda t: ((f"force limit x{f:g}", with_key(t, "fingers", "max_normal_force",
                                                                lambda v, f=f: f * v)) for f in (0.7, 1.3)),
    "friction": lambda t: ((f"friction x{f:g}", friction(t, f)) for f in (0.7, 1.3)),
    "finger-friction": lambda t: ((f"finger friction x{f:g}", with_key(t, "fingers", "mu", lambda v, f=f: f * v))
                                  for f in (0.7, 1.3)),
    "maze": _maze,
    "rolling": _rolling,
}
"""Each family's variants of a task, by name; None where the family does not apply (e.g. no finite force limit)."""


def variants(task: Task, source: str, families: Sequence[str] = tuple(FAMILIES)) -> Iterator[Variant]:
    """Every applicable variant of the task, validated; source names the task file in the variants' names."""
    for family in families:
        for name, changed in FAMILIES[family](task):
            if changed is None:
                continue
            changed["name"] = f"{task['name']} [{name}]"
            try:
                yield Variant(family, changed["name"], changed, parse_problem(changed, f"{source} [{name}]"))
            except ProblemError as error:
                yield Variant(family, changed["name"], changed, None, str(error))
