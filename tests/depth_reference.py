"""TEST ORACLES, not planner code: two slow, independent ways to the minimum translation distance (MTD) that
cmg_ompl.depth computes fast. Both use only shapely and numpy, and neither shares code with cmg_ompl.

- `minkowski_mtd`: the distance from the origin to the boundary of B + (-A), built as the union of the convex hulls
  of the vertex differences of every pair of triangles of A and B (shapely's constrained Delaunay triangulation).
- `directional_mtd`: for each of many directions u, the exact distance s(u) the object must move along u before it
  stops overlapping the obstacle for good (the overlap can only change where a vertex of one polygon crosses an
  edge of the other, so the first event after which an interval is overlap-free is s(u)); the MTD is the least
  s(u) over directions, so this is an upper bound that the finer direction grid brings down to the true value.
"""

from __future__ import annotations

import numpy as np
import shapely

ORIGIN = shapely.Point(0.0, 0.0)


def triangles(vertices: np.ndarray) -> np.ndarray:
    """The triangles (t, 3, 2) of a simple polygon."""
    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(shapely.Polygon(vertices)))
    return np.array([np.asarray(p.exterior.coords)[:3] for p in parts])


def minkowski_mtd(ta: np.ndarray, tb: np.ndarray) -> float:
    """MTD of the polygon made of the world triangles ta out of the polygon made of the triangles tb (module
    docstring; `triangles` makes them)."""
    differences = (tb[None, :, :, None, :] - ta[:, None, None, :, :]).reshape(len(ta) * len(tb), 9, 2)
    union = shapely.union_all(shapely.convex_hull(shapely.multipoints(differences)))
    if not shapely.contains_xy(union, 0.0, 0.0):
        return 0.0
    return float(shapely.distance(shapely.boundary(union), ORIGIN))


def _ray_hits(points: np.ndarray, edges_start: np.ndarray, edges_end: np.ndarray, u: np.ndarray) -> np.ndarray:
    """All s > 0 at which a point p + s u crosses the segment [e0, e1], for every point and segment."""
    d = edges_end - edges_start
    rel = edges_start[None, :, :] - points[:, None, :]
    denominator = u[0] * d[:, 1] - u[1] * d[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (rel[..., 0] * d[:, 1] - rel[..., 1] * d[:, 0]) / denominator
        w = (rel[..., 0] * u[1] - rel[..., 1] * u[0]) / denominator
    hit = np.isfinite(s) & (s > 0.0) & (w >= 0.0) & (w <= 1.0)
    return s[hit]


def directional_mtd(a: np.ndarray, b: np.ndarray, angles: np.ndarray) -> float:
    """min over the directions at `angles` of the exact separating distance along each (module docstring)."""
    shape_b = shapely.Polygon(b)
    ends_a, ends_b = np.roll(a, -1, axis=0), np.roll(b, -1, axis=0)
    if shapely.area(shapely.intersection(shapely.Polygon(a), shape_b)) <= 1e-14:
        return 0.0
    best = np.inf
    for angle in angles:
        u = np.array([np.cos(angle), np.sin(angle)])
        events = np.unique(np.concatenate([[0.0], _ray_hits(a, b, ends_b, u), _ray_hits(b, a, ends_a, -u)]))
        following = np.append(events[1:], events[-1] + 1.0)
        keep = events < best
        if not keep.any():
            continue
        events, middles = events[keep], 0.5 * (events[keep] + following[keep])
        moved = shapely.polygons(a[None, :, :] + middles[:, None, None] * u)
        free = shapely.area(shapely.intersection(moved, shape_b)) <= 1e-14
        if free.any():
            best = float(events[np.argmax(free)])
    return best
