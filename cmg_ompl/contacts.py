"""Environment contacts, penetration depth and finger clearance (cmg_ompl.clearance) among polygonal obstacles.

Conventions (docs/design.md): edge k of a polygon joins vertex k and vertex k+1 (mod N); a contact normal is a
unit vector from the environment into the object; a signed distance is negative when the features penetrate.

Contacts are vertex-edge pairs, found both ways: an object vertex against an obstacle edge (normal: the obstacle
edge's outward normal) and an obstacle vertex against an object edge (normal: the object edge's inward normal),
plus separated vertex-vertex pairs. The contact point is the vertex; the other feature's closest point lies on the
normal line through it, |distance| away, so the normal force and the normal velocity are the same for either.

- A vertex outside a polygon touches an edge when its projection falls on the segment (ends included) and its
  signed distance to the edge's line is in (-GEOMETRY_EPS, threshold). When the projection falls on an end of the
  segment, the vertex's two neighbours must also lie no deeper than the vertex behind that line, so the vertex's
  polygon stays locally outside it; a corner flush with the end of a face thus gives the face normal only.
- A vertex strictly inside a polygon (farther than GEOMETRY_EPS from its boundary) touches only its closest
  uncovered edges of that polygon (ties all count), at minus its distance to them; there is no depth bound: the
  planner rejects deep poses through `penetration`. (Inside a part thinner than the threshold it also touches the
  far side of that part from outside.) Covered edges (`covered_edges`) touch nothing but still bound the polygon.
- A vertex exactly on a vertex (within GEOMETRY_EPS) gives one contact for each of the four edges there whose
  line separates the two polygons locally: one for a corner flush with the end of a face, the two faces of a
  concave corner, and the two extreme normals for two convex corners tip to tip (between them they span every
  normal such a contact can push along). Vertices closer than the threshold but apart, each beyond both edges of
  the other's corner, give one contact along the line joining them; an obstacle corner with a covered edge is no
  corner of the environment (a wall's foot on a floor) and gives none.
- Duplicates (points and normals both within CONTACT_MERGE, e.g. a corner found from both sides) are merged.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
import shapely

from cmg_ompl import se2
from cmg_ompl.clearance import Clearance
from cmg_ompl.depth import Pieces, depths, swept_depths
from cmg_ompl.polygons import Polygon, cross
from cmg_ompl.tolerances import CONTACT_DISTANCE, CONTACT_MERGE, GEOMETRY_EPS


Pair = tuple[Sequence[float], Sequence[float]]
"""A contact's point and unit normal in the object frame, (x, y) each."""


@dataclass(frozen=True, eq=False)
class LocalContacts:
    """Environment contacts in the object frame, as the mechanics takes them: (point, normal) pairs and gaps, their
    signed distances, in plain floats (faster than numpy for a handful of contacts).

    See also points and normals, the same as (n, 2) arrays, for the callers that compute with arrays."""

    pairs: list[Pair]
    gaps: list[float]

    def __len__(self) -> int:
        return len(self.gaps)

    @property
    def points(self) -> np.ndarray:
        """The contact points as an (n, 2) array."""
        return np.array([p for p, _ in self.pairs], dtype=float).reshape(-1, 2)

    @property
    def normals(self) -> np.ndarray:
        """The unit normals as an (n, 2) array."""
        return np.array([n for _, n in self.pairs], dtype=float).reshape(-1, 2)


@dataclass(frozen=True, eq=False)
class Contacts:
    """Environment contacts: points (n, 2), unit normals (n, 2) into the object, signed distances (n,)."""

    points: np.ndarray
    normals: np.ndarray
    distances: np.ndarray

    def __len__(self) -> int:
        return len(self.distances)

    @staticmethod
    def empty() -> Contacts:
        """No contacts."""
        return Contacts(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))

    def in_object_frame(self, q: ArrayLike) -> LocalContacts:
        """The contacts in the frame of the object at pose q: points R^T (p - t), normals R^T n, the same gaps."""
        return LocalContacts(list(zip(se2.to_object(q, self.points.tolist()),
                                      se2.rotate(-float(q[2]), self.normals.tolist()))), self.distances.tolist())


def _corners(polygon: Polygon) -> np.ndarray:
    """Per vertex: True where the outline turns strictly convexly there (neither reflex nor straight)."""
    incoming = np.roll(polygon.edge_directions, 1, axis=0)
    turns = cross(incoming, polygon.edge_directions) * (1.0 if polygon.ccw else -1.0)
    return turns > GEOMETRY_EPS


def _edge_basis(polygons: Sequence[Polygon], sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows [D^T | N^T | sign N^T] (2, 3k) of the polygons' unit edge directions and outward normals, and the
    terms [v . d + l/2 | v . n | 0] (3k,) of each edge's start v and length l: x . d - (v . d + l/2) is how far x
    lies along the edge from its midpoint, x . n - v . n how far in front of its line; sign N is the contact
    normal (into the object) of a contact on the edge."""
    vertices = np.concatenate([p.vertices for p in polygons])
    directions = np.concatenate([p.edge_directions for p in polygons])
    normals = np.concatenate([p.outward_normals for p in polygons])
    middles = np.einsum("ij,ij->i", vertices, directions) + np.concatenate([p.edge_lengths for p in polygons]) / 2.0
    terms = np.concatenate([middles, np.einsum("ij,ij->i", vertices, normals), np.zeros(len(vertices))])
    return np.concatenate([directions.T, normals.T, sign * normals.T], axis=1), terms


def _homogeneous(points: np.ndarray) -> np.ndarray:
    """Rows [x, y, 1] of points (k, 2)."""
    return np.column_stack([points, np.ones(len(points))])


@dataclass(frozen=True, eq=False)
class _Scene:
    """The object and some obstacles stacked for one combined vertex-edge pass in the world frame.

    Index k < n is object vertex k and object edge k, which starts at it; n + j is obstacle vertex/edge j.
    Polygon 0 is the object, polygon 1 + i is obstacle i. `basis` (5, 5K) holds, column by column (the along,
    the offset, the contact normal, then the start and the end side columns of all K edges), the object edges'
    vectors in the object frame (rows 0-1), the obstacle edges' in the world (rows 2-3) and the terms of
    `_edge_basis` (row 4), so that one product maps it to the world at any pose (`_pass`); the side column of an
    edge's start (end) vertex is the sum of the offset columns of the two edges meeting there. `apart` is +inf for
    the (vertex, edge) pairs of one polygon, 0 for the pairs of the object and an obstacle: added to the offsets,
    it keeps every test off the pairs of one polygon. `covered` is +inf on the columns of covered obstacle edges
    and 0 elsewhere (None when none is covered): added to the offsets and distances, it keeps contacts off them.
    `before_start` (-l/2 - eps) and `prev_beyond_end` (l/2 + eps of the edge ending at the vertex) bound the along
    positions, measured from each edge's midpoint, of a vertex beyond the ends of edges; `corner_before_start` is
    `before_start` for the (object vertex, obstacle vertex) pairs, both convex and the obstacle's with neither
    edge covered, and -inf for every other pair. `neighbours` is `next` followed by `prev`, for one gather of both
    neighbours' rows. `kept` lists the obstacles' indices in the environment, `convex_obstacles` whether they are
    all convex.
    """

    obstacle_points: np.ndarray
    basis: np.ndarray
    apart: np.ndarray
    covered: np.ndarray | None
    half_lengths: np.ndarray
    before_start: np.ndarray
    prev_beyond_end: np.ndarray
    owner: np.ndarray
    firsts: np.ndarray
    next: np.ndarray
    prev: np.ndarray
    neighbours: np.ndarray
    corner_before_start: np.ndarray
    kept: tuple[int, ...] = ()
    convex_obstacles: bool = False


COVER_PROBE = 1e-7
"""How far outside an obstacle's edge covered_edges probes for other obstacles: off the edge's own line by far more
than shapely's rounding, and by far less than CONTACT_DISTANCE, so that only an edge buried in a neighbour counts."""


def covered_edges(obstacles: Sequence[Polygon]) -> list[np.ndarray]:
    """Per obstacle, a mask of the edges buried in the other obstacles: points just outside along the whole edge
    lie inside another obstacle (a wall's foot standing on a floor). Nothing can touch such an edge."""
    masks = []
    fractions = np.linspace(0.0, 1.0, 9)[1:-1]
    for i, obstacle in enumerate(obstacles):
        others = [shapely.Polygon(o.vertices) for j, o in enumerate(obstacles) if j != i]
        if not others:
            masks.append(np.zeros(len(obstacle.vertices), dtype=bool))
            continue
        union = shapely.union_all(others)
        starts, directions = obstacle.edge_starts, obstacle.edge_directions
        lengths = obstacle.edge_lengths
        points = (starts[:, None, :] + fractions[None, :, None] * (lengths[:, None, None] * directions[:, None, :])
                  + COVER_PROBE * obstacle.outward_normals[:, None, :])
        masks.append(shapely.contains_xy(union, points[..., 0], points[..., 1]).all(axis=1))
    return masks


def _compile(obj: Polygon, obstacles: Sequence[Polygon], covered: Sequence[np.ndarray]) -> _Scene:
    """The scene of obj among the obstacles (index layout in `_Scene`); covered obstacle edges take no part."""
    polygons = (obj, *obstacles)
    counts = np.array([len(p.vertices) for p in polygons])
    n, total = int(counts[0]), int(counts.sum())
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    owner = np.repeat(np.arange(len(polygons)), counts)
    local = np.arange(total) - firsts[owner]
    prev_vertex = firsts[owner] + (local - 1) % counts[owner]
    next_vertex = firsts[owner] + (local + 1) % counts[owner]
    half_lengths = np.concatenate([p.edge_lengths for p in polygons]) / 2.0
    on_object = owner == 0
    convex = np.concatenate([_corners(p) for p in polygons])
    object_columns = np.arange(n) + total * np.arange(3)[:, None]
    obstacle_columns = np.arange(n, total) + total * np.arange(3)[:, None]
    basis = np.zeros((5, 3 * total))
    basis[0:2, object_columns.ravel()], basis[4, object_columns.ravel()] = _edge_basis([obj], -1.0)
    basis[2:4, obstacle_columns.ravel()], basis[4, obstacle_columns.ravel()] = _edge_basis(obstacles, 1.0)
    offsets = basis[:, total:2 * total]
    basis = np.concatenate([basis, offsets + offsets[:, prev_vertex], offsets + offsets[:, next_vertex]], axis=1)
    buried = np.concatenate([np.zeros(n, dtype=bool), *covered])
    return _Scene(
        obstacle_points=_homogeneous(np.concatenate([o.vertices for o in obstacles])),
        basis=basis,
        apart=np.where(on_object[:, None] == on_object[None, :], np.inf, 0.0),
        covered=np.where(buried, np.inf, 0.0) if buried.any() else None,
        half_lengths=half_lengths,
        before_start=-half_lengths - GEOMETRY_EPS,
        prev_beyond_end=half_lengths[prev_vertex] + GEOMETRY_EPS,
        owner=owner,
        firsts=firsts,
        next=next_vertex,
        prev=prev_vertex,
        neighbours=np.concatenate([next_vertex, prev_vertex]),
        corner_before_start=np.where((on_object & convex)[:, None]
                                     & (~on_object & convex & ~buried & ~buried[prev_vertex])[None, :],
                                     -half_lengths - GEOMETRY_EPS, -np.inf),
    )


class _Pass(NamedTuple):
    """Every vertex of a scene against every edge, in the world frame at one pose (rows vertices, columns edges).

    along: position of the projection along the edge from its midpoint; beyond: |along| - l/2, how far the
    projection lies beyond the nearer end of the segment (negative within it); offset: signed distance to the
    edge's line, positive outside (+inf within one polygon or to a covered edge); lines: the same without the
    +inf; distance: to the segment (+inf within one polygon, covered edges included); inside (K, P): the vertex
    lies strictly inside the polygon.
    """

    points: np.ndarray
    normals: np.ndarray
    along: np.ndarray
    beyond: np.ndarray
    offset: np.ndarray
    lines: np.ndarray
    distance: np.ndarray
    inside: np.ndarray


def _pass(scene: _Scene, world: np.ndarray, cos: float, sin: float, x: float, y: float) -> _Pass:
    """The vertex-edge pass with the object at pose (x, y, theta) and its vertices `world` = [v_world, 1] rows.

    One product maps the basis to the world: object edge frames turn by R(theta), and the last row becomes minus
    each edge's world terms, -(t . R d + v . d + l/2) for an object edge, so that [p, 1] @ edges starts (along, offset).
    The distance to the segment is hypot(offset, max(beyond, 0)).
    A vertex p is inside a polygon iff its side s < 0 at its nearest boundary point c, over all the edges, covered
    or not: s = (p - c) . n, with n the edge's outward normal where c lies within the edge, and the sum of the
    outward normals of the two edges at a vertex c (its pseudo-normal: both offsets are >= 0 at a convex vertex,
    <= 0 at a reflex one, even on one edge's line). This needs no separate point-in-polygon test. Asking all the
    edges tied within GEOMETRY_EPS keeps a near tie from deciding: p is outside iff an edge with s >= -eps is
    within eps of its nearest, or it lies within eps of the boundary.
    """
    k = len(scene.half_lengths)
    mixer = np.array([[cos, -sin, 1.0, 0.0, 0.0], [sin, cos, 0.0, 1.0, 0.0],
                      [-(x * cos + y * sin), x * sin - y * cos, 0.0, 0.0, -1.0]])
    edges = mixer @ scene.basis
    points = np.concatenate([world, scene.obstacle_points])
    projections = points @ edges
    along, lines = projections[:, :k], projections[:, k:2 * k]
    offset = lines + scene.apart
    beyond = np.abs(along) - scene.half_lengths
    distance = np.hypot(offset, np.maximum(beyond, 0.0))
    side = np.where(beyond > 0.0, np.where(along > 0.0, projections[:, 4 * k:], projections[:, 3 * k:4 * k]), lines)
    nearest = np.minimum.reduceat(distance, scene.firsts, axis=1)
    outside = np.minimum.reduceat(np.where(side >= -GEOMETRY_EPS, distance, np.inf), scene.firsts, axis=1)
    inside = (outside > nearest + GEOMETRY_EPS) & (nearest > GEOMETRY_EPS)
    if scene.covered is not None:
        offset = offset + scene.covered
    return _Pass(points[:, :2], edges[:2, 2 * k:3 * k].T, along, beyond, offset, lines, distance, inside)


def _edge_contacts(scene: _Scene, p: _Pass, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex-edge contacts (points, normals, distances), both ways round (module docstring). A vertex inside a
    polygon is behind its closest uncovered edges there: those within eps of the nearest (none if all are covered)."""
    tol = GEOMETRY_EPS
    near = (p.offset > -tol) & (p.offset < threshold)
    touching = near & (p.beyond < -tol)
    at_end = near & (np.abs(p.beyond) <= tol)
    if np.count_nonzero(at_end):
        neighbours = p.offset[scene.neighbours]  # rows: the next vertices, then the previous ones
        touching |= at_end & (np.minimum(neighbours[:len(at_end)], neighbours[len(at_end):]) >= p.offset - tol)
    if np.count_nonzero(p.inside):
        usable = p.distance if scene.covered is None else p.distance + scene.covered
        nearest = np.minimum.reduceat(usable, scene.firsts, axis=1)
        behind = usable <= np.where(p.inside & (nearest < np.inf), nearest + tol, -np.inf)[:, scene.owner]
        rows, cols = np.nonzero(touching | behind)
        distances = np.where(behind, -usable, p.offset)[rows, cols]
    else:
        rows, cols = np.nonzero(touching)
        distances = p.offset[rows, cols]
    return p.points.take(rows, axis=0), p.normals.take(cols, axis=0), distances


def _corner_contacts(scene: _Scene, p: _Pass, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Separated convex vertex-vertex contacts, each vertex beyond both edges at the other (module docstring),
    or None if there are none. Vertex j starts edge j and ends edge prev[j]."""
    candidates = (p.along < scene.corner_before_start) & (p.distance < threshold)
    if not np.count_nonzero(candidates):
        return None
    rows, cols = np.nonzero(candidates)
    beyond = (p.along < scene.before_start) & (p.along[:, scene.prev] > scene.prev_beyond_end)
    keep = beyond[rows, cols] & beyond[cols, rows]
    if not np.count_nonzero(keep):
        return None
    rows, cols = rows[keep], cols[keep]
    gaps = p.distance[rows, cols]
    return p.points[rows], (p.points[rows] - p.points[cols]) / gaps[:, None], gaps


def _merged(points: np.ndarray, normals: np.ndarray, distances: np.ndarray) -> Contacts:
    """The contacts without later duplicates: contact j goes when an earlier contact i < j has its point and its
    normal both within CONTACT_MERGE (per coordinate). Plain floats: there are only a few contacts."""
    if len(distances) > 1:
        rows = [(*point, *normal) for point, normal in zip(points.tolist(), normals.tolist())]
        keep = []
        for j, (px, py, nx, ny) in enumerate(rows):
            for qx, qy, mx, my in rows[:j]:
                if (abs(px - qx) < CONTACT_MERGE and abs(py - qy) < CONTACT_MERGE and abs(nx - mx) < CONTACT_MERGE
                        and abs(ny - my) < CONTACT_MERGE):
                    break
            else:
                keep.append(j)
        if len(keep) < len(distances):
            points, normals, distances = points.take(keep, axis=0), normals.take(keep, axis=0), distances.take(keep)
    return Contacts(points, normals, distances)


def _convex_depth(scene: _Scene, p: _Pass) -> float:
    """`depth.depths`, the largest over the obstacles, for a convex object among convex obstacles, read off the
    pass: per obstacle, the separating-axis theorem's -max over the edges of either polygon of the least signed
    distance of the other polygon's vertices to that edge's line."""
    n, starts = int(scene.firsts[1]), scene.firsts[1:] - scene.firsts[1]
    along_obstacle_edges = np.maximum.reduceat(p.lines[:n, n:].min(axis=0), starts)
    along_object_edges = np.minimum.reduceat(p.lines[n:, :n], starts, axis=0).max(axis=1)
    depth = -float(np.maximum(along_obstacle_edges, along_object_edges).min())
    return depth if depth > GEOMETRY_EPS else 0.0


def _separated(scene: _Scene, p: _Pass) -> bool:
    """Whether every obstacle of the scene, all convex, has an edge whose line has every object vertex on its outer
    side (within GEOMETRY_EPS): then no interiors meet, and the depth is 0."""
    n = int(scene.firsts[1])
    return bool(np.maximum.reduceat(p.lines[:n, n:].min(axis=0), scene.firsts[1:] - n).min() >= -GEOMETRY_EPS)


def _deepest_vertex(scene: _Scene, p: _Pass) -> float:
    """The largest distance of a vertex strictly inside the other side's polygon from that polygon's boundary, 0 if
    none is: a lower bound on the depth, as a translation that separates the two must carry that vertex out."""
    if not p.inside.any():
        return 0.0
    return float(np.minimum.reduceat(p.distance, scene.firsts, axis=1)[p.inside].max())


@dataclass(frozen=True, eq=False)
class _Compiled:
    """An object's vertices as rows [v, 1] and its scenes, one per subset of near obstacles (keyed by the mask)."""

    points: np.ndarray
    scenes: dict[bytes, _Scene]


class Environment:
    """The obstacles, precompiled into stacked numpy arrays for fast queries.

    A query first keeps the obstacles whose bounding boxes come near the object's; the stacked arrays of the
    object with each such subset of obstacles are compiled once and kept while the object lives, and so are the
    object's convex pieces for `penetration`. The last pose's pass is kept too, so repeated queries at one pose
    share it.
    """

    def __init__(self, obstacles: Sequence[Polygon]) -> None:
        self.obstacles = tuple(obstacles)
        self._boxes = [(*o.vertices.min(axis=0).tolist(), *(-o.vertices.max(axis=0)).tolist()) for o in self.obstacles]
        self._none_near = np.zeros(len(self.obstacles), dtype=bool).tobytes()
        self._compiled: weakref.WeakKeyDictionary[Polygon, _Compiled] = weakref.WeakKeyDictionary()
        self._last: tuple[Polygon, tuple[bytes, float], tuple[_Scene, _Pass] | None] | None = None
        self._covered = covered_edges(self.obstacles)
        self._pieces: weakref.WeakKeyDictionary[Polygon, Pieces] = weakref.WeakKeyDictionary()
        self._obstacle_pieces: dict[tuple[int, ...], Pieces] = {}
        self._clearance = Clearance(self.obstacles)

    def __reduce__(self) -> tuple:
        """Pickle as the obstacles alone; the compiled arrays are rebuilt on use."""
        return Environment, (self.obstacles,)

    def _posed_pass(self, obj: Polygon, q, margin: float) -> tuple[_Scene, _Pass] | None:
        """The scene and pass of the object at pose q among the obstacles whose boxes come within margin of its
        box (boxes compared as [xmin, ymin, -xmax, -ymax] < [xmax, ymax, -xmin, -ymin] + margin); None if none."""
        if not self.obstacles:
            return None
        q = np.asarray(q, dtype=float)
        key = (q.tobytes(), margin)
        if self._last is not None and self._last[0] is obj and self._last[1] == key:
            return self._last[2]
        posed = self._fresh_pass(obj, q, margin)
        self._last = (obj, key, posed)
        return posed

    def _near(self, obj: Polygon, x: float, y: float, cos: float, sin: float, margin: float
              ) -> tuple[_Compiled, np.ndarray, bytes]:
        """The object's compiled rows, its world vertices [R v + t, 1] at pose (x, y, theta) (cos, sin of theta),
        and the mask (one byte per obstacle) of the obstacles whose boxes come within margin of its box. One product
        gives the world vertices and, in the last four columns, [x, y, -x, -y] + margin, whose column maxima bound
        the object's box."""
        compiled = self._compiled.get(obj)
        if compiled is None:
            compiled = self._compiled[obj] = _Compiled(_homogeneous(obj.vertices), {})
        posed = compiled.points @ np.array([[cos, sin, 0.0, cos, sin, -cos, -sin],
                                            [-sin, cos, 0.0, -sin, cos, sin, -cos],
                                            [x, y, 1.0, x + margin, y + margin, margin - x, margin - y]])
        ux, uy, uz, uw = posed[:, 3:].max(axis=0).tolist()
        subset = bytes([bx < ux and by < uy and bz < uz and bw < uw for bx, by, bz, bw in self._boxes])
        return compiled, posed, subset

    def _fresh_pass(self, obj: Polygon, q: np.ndarray, margin: float) -> tuple[_Scene, _Pass] | None:
        """`_posed_pass` without the last-pose memory."""
        x, y, theta = q.tolist()
        cos, sin = math.cos(theta), math.sin(theta)
        compiled, posed, subset = self._near(obj, x, y, cos, sin, margin)
        if subset == self._none_near:
            return None
        scene = compiled.scenes.get(subset)
        if scene is None:
            kept = np.flatnonzero(np.frombuffer(subset, dtype=bool))
            scene = compiled.scenes[subset] = replace(
                _compile(obj, [self.obstacles[i] for i in kept], [self._covered[i] for i in kept]),
                kept=tuple(kept.tolist()), convex_obstacles=all(self.obstacles[i].convex for i in kept))
        return scene, _pass(scene, posed[:, :3], cos, sin, x, y)

    def contacts(self, obj: Polygon, q: ArrayLike, threshold: float = CONTACT_DISTANCE) -> Contacts:
        """The contacts (module docstring) of the object at pose q with signed distance < threshold."""
        posed = self._posed_pass(obj, q, threshold + GEOMETRY_EPS)
        if posed is None:
            return Contacts.empty()
        scene, p = posed
        points, normals, distances = _edge_contacts(scene, p, threshold)
        corners = _corner_contacts(scene, p, threshold)
        if corners is not None:
            points, normals, distances = (np.concatenate(pair) for pair in zip((points, normals, distances), corners))
        return _merged(points, normals, distances)

    def penetration(self, obj: Polygon, q: ArrayLike) -> float:
        """Penetration depth >= 0 of the object at pose q: the largest over the obstacles of the minimum
        translation distance that separates the object from it (cmg_ompl.depth); 0 when touching or apart.
        Only the obstacles whose boxes come near the object's can overlap it (the pass `contacts` shares)."""
        return self._depth(obj, q, math.inf)

    def penetrates(self, obj: Polygon, q: ArrayLike, limit: float) -> bool:
        """Whether the penetration depth at pose q exceeds limit; a vertex deeper than limit inside the other
        polygon answers without the convex pieces (its depth is a lower bound of the MTD)."""
        return self._depth(obj, q, limit) > limit

    def _depth(self, obj: Polygon, q: ArrayLike, limit: float) -> float:
        """The penetration depth at q, or where it exceeds limit possibly a smaller value that does. From the pass:
        the separating-axis depth of a convex object among convex obstacles; 0 where every convex obstacle lies
        beyond one of its edges; the deepest vertex's depth when above limit. Otherwise the pieces (depth.depths)."""
        posed = self._posed_pass(obj, q, CONTACT_DISTANCE + GEOMETRY_EPS)
        if posed is None:
            return 0.0
        scene, p = posed
        if scene.convex_obstacles and obj.convex:
            return _convex_depth(scene, p)
        if scene.convex_obstacles and _separated(scene, p):
            return 0.0
        if limit < math.inf:
            deepest = _deepest_vertex(scene, p)
            if deepest > limit:
                return deepest
        x, y, theta = np.asarray(q, dtype=float).tolist()
        return float(depths(self._object_pieces(obj), math.cos(theta), math.sin(theta), x, y,
                            self._pieces_of(scene.kept)).max())

    def swept_penetration(self, obj: Polygon, q: ArrayLike, xi: ArrayLike, arcs: bool = True,
                          within: float = -math.inf) -> float:
        """An upper bound on the penetration of the object along the motion q exp(t xi), t in [0, 1] (|omega| < pi):
        `depth.swept_depths` over the obstacles whose boxes come within the longest vertex path of the object's at q;
        exact where one separating axis is the least throughout (see depth). With arcs False, the cheaper bound of
        the vertices' chords widened by their sagittas. A caller that asks only whether the bound is at most
        `within` may get a looser one that is."""
        q, xi = np.asarray(q, dtype=float), np.asarray(xi, dtype=float)
        x, y, theta = q.tolist()
        _, _, subset = self._near(obj, x, y, math.cos(theta), math.sin(theta),
                                  obj.travel(xi) + CONTACT_DISTANCE + GEOMETRY_EPS)
        if subset == self._none_near:
            return 0.0
        kept = tuple(np.flatnonzero(np.frombuffer(subset, dtype=bool)).tolist())
        return float(swept_depths(self._object_pieces(obj), q, xi, self._pieces_of(kept), arcs, within).max())

    def _object_pieces(self, obj: Polygon) -> Pieces:
        pieces = self._pieces.get(obj)
        if pieces is None:
            pieces = self._pieces[obj] = Pieces.of([obj.vertices])
        return pieces

    def _pieces_of(self, kept: tuple[int, ...]) -> Pieces:
        obstacles = self._obstacle_pieces.get(kept)
        if obstacles is None:
            obstacles = self._obstacle_pieces[kept] = Pieces.of([self.obstacles[i].vertices for i in kept])
        return obstacles

    def square_clear(self, centres: ArrayLike, size: float) -> list[bool]:
        """Per world centre (x, y): whether the axis-aligned square of side size (a point if 0) there misses every
        obstacle eroded by FINGER_CLEARANCE (cmg_ompl.clearance)."""
        return self._clearance.square_clear(centres, size)
