"""Penetration depth as the minimum translation distance (MTD), exact for non-convex polygons.

depth(A, B) = min { |t| : the interiors of A + t and B are disjoint }: how far the object A must move, in the best
direction, to leave obstacle B; 0 when they are apart or touching.

With convex pieces A = U A_i and B = U B_j, A + t meets B iff t lies in some Minkowski difference
M_ij = B_j + (-A_i), so depth(A, B) is the distance from the origin to the boundary of U M_ij when the origin is
inside that union. For convex A_i, B_j the separating-axis theorem gives M_ij as the half-planes u . t <= h(u) over
its facet normals u (B_j's outward edge normals and minus A_i's), h(u) = max_b u . b - min_a u . a; the origin is
inside when every h(u) > 0, at distance min_u h(u) from the boundary. A pair of convex polygons is one such pair;
otherwise the union's boundary is measured with shapely.

The object's depth among obstacles is the largest of its depths to each obstacle.

Along a motion q exp(t xi), t in [0, 1], `swept_depths` bounds the depth from above: with the obstacles in the frame
of q, each separating axis u's overlap h_u(t) has a maximum over t in closed form (each vertex moves on a circular
arc, see `lowest_along`), and depth(t) = min_u h_u(t) <= min_u max_t h_u(t). The bound is exact where one axis is
the least throughout, and loose where the least axis changes within the motion (a corner passed): there the caller
halves the motion. For non-convex polygons it bounds the depth of their convex hulls, which is at least theirs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike

from cmg_ompl import se2
from cmg_ompl.polygons import cross
from cmg_ompl.tolerances import GEOMETRY_EPS


def _is_convex_ccw(vertices: np.ndarray) -> bool:
    """True when the counter-clockwise vertices turn left (or go straight) at every vertex."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    return bool(np.all(cross(edges, np.roll(edges, -1, axis=0)) >= -GEOMETRY_EPS))


def convex_pieces(vertices: np.ndarray) -> list[np.ndarray]:
    """Convex polygons (counter-clockwise vertex arrays) whose union is the simple polygon `vertices`.

    Hertel-Mehlhorn: a constrained Delaunay triangulation, then two pieces sharing a diagonal are merged while the
    merged piece stays convex. A convex polygon is its own single piece."""
    outline = shapely.Polygon(vertices)
    if shapely.equals(outline, shapely.convex_hull(outline)):
        ring = np.asarray(shapely.orient_polygons(outline).exterior.coords)[:-1]
        return [ring]
    triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(outline))
    pieces = [np.asarray(shapely.orient_polygons(t).exterior.coords)[:-1] for t in triangles]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                joined = _joined(pieces[i], pieces[j])
                if joined is not None and _is_convex_ccw(joined):
                    pieces[i] = joined
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _joined(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The polygon of counter-clockwise pieces a and b glued along a shared edge, or None if they share none.
    The shared edge runs u -> v in a and v -> u in b."""
    keys = [tuple(p) for p in b.tolist()]
    for k, (u, v) in enumerate(zip(a.tolist(), np.roll(a, -1, axis=0).tolist())):
        if tuple(v) in keys and keys[(keys.index(tuple(v)) + 1) % len(keys)] == tuple(u):
            start = keys.index(tuple(u))
            rest = [b[(start + m) % len(b)] for m in range(1, len(b) - 1)]  # b after u, up to before v
            return np.array([*a[:k + 1], *rest, *a[k + 1:]])
    return None


@dataclass(frozen=True, eq=False)
class Pieces:
    """Convex pieces of some polygons, stacked: vertices and outward unit edge normals (P, K, 2), each piece padded
    to K by repeating its last vertex and normal (which changes no max, min or hull); offsets (P, K) = normal .
    edge start, the half-plane n . x <= offset of each edge; owner (P,) the polygon each piece belongs to; single
    (polygons,) whether that polygon is one convex piece; hulls the polygons' convex hulls as one piece each
    (None when every polygon is convex: they are their own hulls); points (P K, 3) the vertices as rows [v, 1] and
    planes (P K, 3) the edges as rows [normal, offset], flat."""

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    owner: np.ndarray
    single: np.ndarray
    hulls: Pieces | None
    points: np.ndarray = field(init=False, repr=False)
    planes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        flat = self.vertices.reshape(-1, 2)
        object.__setattr__(self, "points", np.column_stack([flat, np.ones(len(flat))]))
        object.__setattr__(self, "planes", np.column_stack([self.normals.reshape(-1, 2), self.offsets.ravel()]))

    @staticmethod
    def of(polygons: Sequence[np.ndarray]) -> Pieces:
        """The convex pieces of the simple polygons (vertex arrays, either orientation)."""
        per_polygon = [convex_pieces(np.asarray(v, dtype=float)) for v in polygons]
        single = np.array([len(p) == 1 for p in per_polygon])
        hulls = None
        if not single.all():
            hulls = Pieces._stacked([[_hull(v)] for v in polygons], single=np.ones(len(polygons), dtype=bool))
        return Pieces._stacked(per_polygon, single, hulls)

    @staticmethod
    def _stacked(per_polygon: list[list[np.ndarray]], single: np.ndarray, hulls: Pieces | None = None) -> Pieces:
        flat = [piece for pieces in per_polygon for piece in pieces]
        size = max(len(p) for p in flat)
        vertices = np.array([np.concatenate([p, np.repeat(p[-1:], size - len(p), axis=0)]) for p in flat])
        edges = np.array([np.concatenate([np.roll(p, -1, axis=0) - p, np.repeat(p[:1] - p[-1:], size - len(p), axis=0)])
                          for p in flat])
        normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1) / np.hypot(edges[..., 0], edges[..., 1])[..., None]
        offsets = np.einsum("pkj,pkj->pk", normals, vertices)
        owner = np.repeat(np.arange(len(per_polygon)), [len(p) for p in per_polygon])
        return Pieces(vertices, normals, offsets, owner, single, hulls)

    def turned(self, cos: float, sin: float, x: float, y: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vertices, normals and offsets of the pieces rotated by (cos, sin) and moved by (x, y)."""
        rotation = np.array([[cos, sin], [-sin, cos]])
        shift = np.array([x, y])
        normals = self.normals @ rotation
        return self.vertices @ rotation + shift, normals, self.offsets + normals @ shift


def _hull(vertices: np.ndarray) -> np.ndarray:
    """The convex hull's vertices, counter-clockwise."""
    hull = shapely.orient_polygons(shapely.convex_hull(shapely.multipoints(np.asarray(vertices, dtype=float))))
    return np.asarray(hull.exterior.coords)[:-1]


def _pair_depths(a: tuple[np.ndarray, np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray, np.ndarray]
                 ) -> np.ndarray:
    """min_u h(u) (module docstring) of every pair of convex pieces (A_i, B_j), (pa, pb): positive exactly when
    they overlap, and then their depth. a and b are (vertices, normals, offsets) as `Pieces.turned` gives them."""
    (va, na, ca), (vb, nb, cb) = a, b
    pa, ka, pb, kb = len(va), va.shape[1], len(vb), vb.shape[1]
    lowest_a = (va.reshape(-1, 2) @ nb.reshape(-1, 2).T).reshape(pa, ka, pb, kb).min(axis=1)  # min_a nb . a
    lowest_b = (vb.reshape(-1, 2) @ na.reshape(-1, 2).T).reshape(pb, kb, pa, ka).min(axis=1)  # min_b na . b
    return np.minimum((cb[None] - lowest_a).min(axis=2), (ca[None] - lowest_b).min(axis=2).T)


def _fixed(pieces: Pieces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return pieces.vertices, pieces.normals, pieces.offsets


def depths(obj: Pieces, cos: float, sin: float, x: float, y: float, obstacles: Pieces) -> np.ndarray:
    """depth(object at pose (x, y, theta), obstacle) for each obstacle (module docstring); obj has one polygon.

    The deepest overlapping pair of pieces is a lower bound, the depth of the convex hulls an upper bound (leaving
    a hull leaves what it holds); the union is measured only where the two differ."""
    posed = obj.turned(cos, sin, x, y)
    pair = _pair_depths(posed, _fixed(obstacles)).max(axis=0)
    if obstacles.hulls is None:  # one piece per obstacle
        lower = np.where(pair > GEOMETRY_EPS, pair, 0.0)
        if obj.hulls is None or not lower.any():
            return lower
    else:
        lower = np.zeros(len(obstacles.single))
        np.maximum.at(lower, obstacles.owner, pair)
        lower[lower <= GEOMETRY_EPS] = 0.0
        if not lower.any():
            return lower
    object_hull = posed if obj.hulls is None else obj.hulls.turned(cos, sin, x, y)
    obstacle_hulls = _fixed(obstacles) if obstacles.hulls is None else _fixed(obstacles.hulls)
    upper = _pair_depths(object_hull, obstacle_hulls)[0]
    for o in np.flatnonzero((lower > 0.0) & (upper > lower + GEOMETRY_EPS)).tolist():
        lower[o] = _union_depth(posed[0], obstacles.vertices[obstacles.owner == o])
    return lower


def _union_depth(a: np.ndarray, b: np.ndarray) -> float:
    """The distance from the origin, inside U M_ij, to that union's boundary: M_ij is the convex hull of the
    differences b - a of the vertices of B_j and A_i."""
    differences = (b[None, :, :, None, :] - a[:, None, None, :, :]).reshape(len(a) * len(b), -1, 2)
    hulls = shapely.convex_hull(shapely.multipoints(differences))
    union = shapely.union_all(hulls)
    return float(shapely.distance(shapely.boundary(union), shapely.Point(0.0, 0.0)))


def _track(vx: float, vy: float, w: float) -> np.ndarray:
    """The (3, 6) map [p, 1] @ T = [p, p(1), u] of a point p under exp(t xi), xi = (vx, vy, w): its end p(1) = R(w) p
    + V(w) v and its velocity u = v + w J p, whose length is constant along the arc."""
    c, s = math.cos(w), math.sin(w)
    ex, ey = se2.exp((vx, vy, w))[:2].tolist()
    return np.array([[1.0, 0.0, c, s, 0.0, w], [0.0, 1.0, -s, c, -w, 0.0], [0.0, 0.0, ex, ey, vx, vy]])


def _lowest(track: np.ndarray, directions: np.ndarray, xi: tuple[float, float, float], arcs: bool) -> np.ndarray:
    """min over t in [0, 1] of d . p(t), (P, U), for the points whose `_track` rows under xi are track (P, 6) and the
    directions d (U, 2); |w| < pi. Exact with arcs (see lowest_along); otherwise a lower bound, cheaper: the ends'
    least less each arc's sagitta to its chord, |u| 2 sin^2(w / 4) / |w|, exact for a translation."""
    vx, vy, w = xi
    ends = np.minimum(track[:, :2] @ directions.T, track[:, 2:4] @ directions.T)
    if w == 0.0:
        return ends
    if not arcs:
        return ends - (np.hypot(track[:, 4], track[:, 5]) * (2.0 * math.sin(0.25 * w) ** 2 / abs(w)))[:, None]
    px, py, ux, uy = track[:, 0, None], track[:, 1, None], track[:, 4, None], track[:, 5, None]
    dx, dy = directions[:, 0], directions[:, 1]
    turn = np.mod(np.arctan2(-(ux * dx + uy * dy), ux * dy - uy * dx), np.pi)
    if w < 0.0:
        turn -= np.pi
    inside = turn / w < 1.0  # turn / w >= 0 by construction
    if not inside.any():
        return ends
    c, s = np.cos(turn), np.sin(turn)
    a, b = s / w, 2.0 * np.sin(0.5 * turn) ** 2 / w
    middle = (c * px - s * py + a * vx - b * vy) * dx + (s * px + c * py + b * vx + a * vy) * dy
    return np.where(inside, np.minimum(ends, middle), ends)


def lowest_along(points: np.ndarray, directions: np.ndarray, xi: ArrayLike) -> np.ndarray:
    """min over t in [0, 1] of d . p(t), (P, U), for points p (P, 2) moved by exp(t xi), p(t) = R(wt) p + V(wt) v t,
    and directions d (U, 2); xi = (vx, vy, w) with |w| < pi.

    d . p'(t) = d . R(wt) u = P cos(wt) + Q sin(wt), u = v + w J p, P = d . u, Q = d . J u: for |w| < pi at most
    one stationary point wt = atan2(-P, Q) + k pi lies inside, so the least of t = 0, t = 1 and that point is it.
    With w != 0, p(t) = R(wt) p + (sin(wt) v - 2 sin^2(wt / 2) J v) / w."""
    twist = tuple(np.asarray(xi, dtype=float).tolist())
    track = np.column_stack([points, np.ones(len(points))]) @ _track(*twist)
    return _lowest(track, directions, twist, arcs=True)


def swept_depths(obj: Pieces, q: ArrayLike, xi: ArrayLike, obstacles: Pieces, arcs: bool = True,
                 within: float = -math.inf) -> np.ndarray:
    """An upper bound, per obstacle, on depth(object at q exp(t xi), obstacle) over t in [0, 1] (module docstring);
    obj has one polygon. In the frame of q: obstacle axes, h = offset - min_t min_a u . a(t); the object's axes, with
    the obstacle's vertices b moving by exp(-t xi), h = offset - min_t min_b u . b(t). With arcs False, a looser
    bound (by at most the largest sagitta), cheaper. Where the obstacles' axes alone bound every obstacle within
    `within`, that looser bound is the answer."""
    x, y, theta = np.asarray(q, dtype=float).tolist()
    vx, vy, w = np.asarray(xi, dtype=float).tolist()
    cos, sin = math.cos(theta), math.sin(theta)
    body = obj if obj.hulls is None else obj.hulls
    fixed = obstacles if obstacles.hulls is None else obstacles.hulls
    pieces, size = fixed.offsets.shape
    planes = fixed.planes @ np.array([[cos, -sin, -x], [sin, cos, -y], [0.0, 0.0, 1.0]])  # [n, offset] in q's frame
    lowest_a = _lowest(body.points @ _track(vx, vy, w), planes[:, :2], (vx, vy, w), arcs)
    along_obstacle = (planes[:, 2] - lowest_a.min(axis=0)).reshape(pieces, size).min(axis=1)
    if along_obstacle.max() <= within:
        return np.where(along_obstacle > GEOMETRY_EPS, along_obstacle, 0.0)
    to_q = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [-(cos * x + sin * y), sin * x - cos * y, 1.0]])
    lowest_b = _lowest(fixed.points @ (to_q @ _track(-vx, -vy, -w)), body.planes[:, :2], (-vx, -vy, -w), arcs)
    along_object = (body.planes[:, 2] - lowest_b.reshape(pieces, size, -1).min(axis=1)).min(axis=1)
    bound = np.minimum(along_obstacle, along_object)  # one piece per obstacle: itself or its hull
    return np.where(bound > GEOMETRY_EPS, bound, 0.0)
