"""TEST ORACLE, not planner code: a frozen, deliberately simple copy of the contact code as it stood before its
speed-up (commit 04894d8). tests/test_geometry.py checks the fast `Environment.contacts` against it. Keep it simple
and unchanged: do not optimise it, share code with it or delete it; change it only where the contact rules
themselves change. (The penetration depth has its own brute-force reference: tests/depth_reference.py.)"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cmg_ompl.contacts import Contacts, covered_edges
from cmg_ompl.polygons import Polygon, cross
from cmg_ompl.tolerances import CONTACT_DISTANCE, CONTACT_MERGE, GEOMETRY_EPS


def _corners(polygon: Polygon) -> np.ndarray:
    """Per vertex: True where the outline turns strictly convexly there (neither reflex nor straight)."""
    incoming = np.roll(polygon.edge_directions, 1, axis=0)
    turns = cross(incoming, polygon.edge_directions) * (1.0 if polygon.ccw else -1.0)
    return turns > GEOMETRY_EPS


def _edge_basis(polygons: Sequence[Polygon]) -> tuple[np.ndarray, np.ndarray]:
    """Rows [D^T | N^T] (2, 2k) of the polygons' unit edge directions and outward normals, and the terms
    [v . d | v . n] (2k,) of each edge's start v: x . d - v . d is how far x lies along the edge from its start,
    x . n - v . n how far in front of its line."""
    vertices = np.concatenate([p.vertices for p in polygons])
    directions = np.concatenate([p.edge_directions for p in polygons])
    normals = np.concatenate([p.outward_normals for p in polygons])
    terms = np.concatenate([np.einsum("ij,ij->i", vertices, directions), np.einsum("ij,ij->i", vertices, normals)])
    return np.concatenate([directions.T, normals.T], axis=1), terms


def _homogeneous(points: np.ndarray) -> np.ndarray:
    """Rows [x, y, 1] of points (k, 2)."""
    return np.column_stack([points, np.ones(len(points))])


_EXTENT = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0], [0.0, 0.0, 0.0, 0.0]])
"""Maps rows [x, y, 1] to [x, y, -x, -y], whose column maxima are a box [xmax, ymax, -xmin, -ymin]."""


@dataclass(frozen=True, eq=False)
class _Scene:
    """The object and some obstacles stacked for one combined vertex-edge pass in the world frame.

    Index k < n is object vertex k and object edge k, which starts at it; n + j is obstacle vertex/edge j.
    Polygon 0 is the object, polygon 1 + i is obstacle i. `basis` (5, 2K) holds, column by column (first the
    along, then the offset columns of all K edges), the object edges' directions/normals in the object frame
    (rows 0-1), the obstacle edges' in the world (rows 2-3) and the terms of `_edge_basis` (row 4), so that one
    product maps it to the world at any pose (`_pass`). `apart` is +inf for the (vertex, edge) pairs of one
    polygon, 0 for the pairs of the object and an obstacle: added to the offsets, it keeps every test off the
    pairs of one polygon. `corner_pairs` marks the (object vertex, obstacle vertex) pairs, both convex.
    """

    size: int
    obstacle_points: np.ndarray
    basis: np.ndarray
    apart: np.ndarray
    covered: np.ndarray
    lengths: np.ndarray
    half_lengths: np.ndarray
    interior_half_lengths: np.ndarray
    prev_lengths: np.ndarray
    owner: np.ndarray
    firsts: np.ndarray
    membership: np.ndarray
    next: np.ndarray
    prev: np.ndarray
    corner_pairs: np.ndarray
    normal_signs: np.ndarray


def _compile(obj: Polygon, obstacles: Sequence[Polygon], covered: Sequence[np.ndarray]) -> _Scene:
    """The scene of obj among the obstacles (index layout in `_Scene`); covered obstacle edges take no part."""
    polygons = (obj, *obstacles)
    counts = np.array([len(p.vertices) for p in polygons])
    n, total = int(counts[0]), int(counts.sum())
    firsts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    owner = np.repeat(np.arange(len(polygons)), counts)
    local = np.arange(total) - firsts[owner]
    prev_vertex = firsts[owner] + (local - 1) % counts[owner]
    lengths = np.concatenate([p.edge_lengths for p in polygons])
    on_object = owner == 0
    convex = np.concatenate([_corners(p) for p in polygons])
    object_columns = np.concatenate([np.arange(n), total + np.arange(n)])
    obstacle_columns = np.concatenate([np.arange(n, total), total + np.arange(n, total)])
    basis = np.zeros((5, 2 * total))
    basis[0:2, object_columns], basis[4, object_columns] = _edge_basis([obj])
    basis[2:4, obstacle_columns], basis[4, obstacle_columns] = _edge_basis(obstacles)
    apart = np.where(on_object[:, None] == on_object[None, :], np.inf, 0.0)
    buried = np.zeros(total, dtype=bool)
    buried[n + np.flatnonzero(np.concatenate(covered))] = True
    return _Scene(
        size=n,
        obstacle_points=_homogeneous(np.concatenate([o.vertices for o in obstacles])),
        basis=basis,
        apart=apart,
        covered=np.where(buried, np.inf, 0.0),
        lengths=lengths,
        half_lengths=lengths / 2.0,
        interior_half_lengths=lengths / 2.0 - GEOMETRY_EPS,
        prev_lengths=lengths[prev_vertex],
        owner=owner,
        firsts=firsts,
        membership=(owner[:, None] == np.arange(len(polygons))[None, :]).astype(float),
        next=firsts[owner] + (local + 1) % counts[owner],
        prev=prev_vertex,
        corner_pairs=(on_object & convex)[:, None] & (~on_object & convex & ~buried & ~buried[prev_vertex])[None, :],
        normal_signs=np.where(on_object, -1.0, 1.0)[:, None],
    )


class _Pass(NamedTuple):
    """Every vertex of a scene against every edge, in the world frame at one pose (rows vertices, columns edges).

    along: position of the projection along the edge from its start; offset: signed distance to the edge's line,
    positive outside (+inf within one polygon); excess: how far the projection lies beyond the segment (negative
    before its start); distance: to the segment; nearest (K, P): distance to each polygon's boundary; inside
    (K, P): the vertex lies strictly inside the polygon; behind: the vertex lies strictly inside the edge's polygon
    and this edge is (one of) its closest.
    """

    points: np.ndarray
    normals: np.ndarray
    along: np.ndarray
    offset: np.ndarray
    excess: np.ndarray
    distance: np.ndarray
    nearest: np.ndarray
    inside: np.ndarray
    behind: np.ndarray


def _pass(scene: _Scene, world: np.ndarray, cos: float, sin: float, x: float, y: float) -> _Pass:
    """The vertex-edge pass with the object at pose (x, y, theta) and its vertices `world` = [v_world, 1] rows.

    One product maps the basis to the world: object edge frames turn by R(theta), and the last row becomes minus
    each edge's world terms, -(t . R d + v . d) for an object edge, so that [p, 1] @ edges = (along, offset).
    A vertex is inside a polygon iff, for all its closest edges of that polygon (covered ones included), it lies
    behind the edge's line where its projection falls on the segment, and behind the two lines meeting at the
    nearer end (their offsets summed) where it falls beyond; and it is more than eps from the uncovered edges.
    Asking all the edges tied within GEOMETRY_EPS keeps a near tie with the edge beside a convex vertex from
    deciding.
    """
    k = len(scene.lengths)
    mixer = np.array([[cos, -sin, 1.0, 0.0, 0.0], [sin, cos, 0.0, 1.0, 0.0],
                      [-(x * cos + y * sin), x * sin - y * cos, 0.0, 0.0, -1.0]])
    edges = mixer @ scene.basis
    points = np.concatenate([world, scene.obstacle_points])
    projections = points @ edges
    along, lines = projections[:, :k], projections[:, k:] + scene.apart
    excess = np.maximum(along - scene.lengths, np.minimum(along, 0.0))
    all_distance = np.sqrt(lines * lines + excess * excess)
    all_nearest = np.minimum.reduceat(all_distance, scene.firsts, axis=1)
    all_closest = all_distance <= all_nearest[:, scene.owner] + GEOMETRY_EPS
    side = lines + np.where(excess > 0.0, lines[:, scene.next], np.where(excess < 0.0, lines[:, scene.prev], 0.0))
    offset, distance = lines + scene.covered, all_distance + scene.covered
    nearest = np.minimum.reduceat(distance, scene.firsts, axis=1)
    closest = distance <= nearest[:, scene.owner] + GEOMETRY_EPS
    inside = ((all_closest & (side >= -GEOMETRY_EPS)) @ scene.membership == 0.0) & (nearest > GEOMETRY_EPS)
    return _Pass(points[:, :2], edges[:2, k:].T, along, offset, excess, distance, nearest, inside,
                 closest & inside[:, scene.owner])


def _edge_contacts(scene: _Scene, p: _Pass, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex-edge contacts (points, normals, distances), both ways round (module docstring)."""
    tol = GEOMETRY_EPS
    interior = np.abs(p.along - scene.half_lengths) < scene.interior_half_lengths
    near = (p.offset > -tol) & (p.offset < threshold)
    touching = (near & interior) | p.behind
    at_end = near & ~interior & (np.abs(p.excess) <= tol)
    if at_end.any():
        stays_outside = (p.offset[scene.next] >= p.offset - tol) & (p.offset[scene.prev] >= p.offset - tol)
        touching |= at_end & stays_outside
    rows, cols = np.nonzero(touching)
    distances = np.where(p.behind, -p.distance, p.offset)[rows, cols]
    return p.points[rows], (p.normals * scene.normal_signs)[cols], distances


def _corner_contacts(scene: _Scene, p: _Pass, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Separated convex vertex-vertex contacts, each vertex beyond both edges at the other (module docstring),
    or None if there are none. Vertex j starts edge j and ends edge prev[j]."""
    tol = GEOMETRY_EPS
    before_start = p.along < -tol
    rows, cols = np.nonzero(scene.corner_pairs & before_start & (p.distance < threshold))
    if len(rows):
        beyond = before_start & (p.along[:, scene.prev] > scene.prev_lengths + tol)
        keep = beyond[rows, cols] & beyond[cols, rows]
        rows, cols = rows[keep], cols[keep]
    if not len(rows):
        return None
    gaps = p.distance[rows, cols]
    return p.points[rows], (p.points[rows] - p.points[cols]) / gaps[:, None], gaps


def _merged(points: np.ndarray, normals: np.ndarray, distances: np.ndarray) -> Contacts:
    """The contacts without later duplicates: point and normal both within CONTACT_MERGE (per coordinate)."""
    if len(distances) > 1:
        same_point = np.abs(points[:, None, :] - points[None, :, :]).max(axis=2) < CONTACT_MERGE
        if np.count_nonzero(same_point) > len(distances):
            same_normal = np.abs(normals[:, None, :] - normals[None, :, :]).max(axis=2) < CONTACT_MERGE
            first = (same_point & same_normal).argmax(axis=0)  # the first contact each one repeats (or itself)
            keep = first == np.arange(len(first))
            points, normals, distances = points[keep], normals[keep], distances[keep]
    return Contacts(points, normals, distances)


class ReferenceEnvironment:
    """`Environment.contacts` as it was, without the caches."""

    def __init__(self, obstacles: Sequence[Polygon]) -> None:
        self.obstacles = tuple(obstacles)
        self._boxes = np.array([[*o.vertices.min(axis=0), *-o.vertices.max(axis=0)] for o in self.obstacles])
        self._covered = covered_edges(self.obstacles)

    def _fresh_pass(self, obj: Polygon, q, margin: float) -> tuple[_Scene, _Pass] | None:
        """The scene and pass of the object at pose q among the obstacles whose boxes come within margin of its box."""
        if not self.obstacles:
            return None
        x, y, theta = np.asarray(q, dtype=float).tolist()
        cos, sin = math.cos(theta), math.sin(theta)
        world = _homogeneous(obj.vertices) @ np.array([[cos, sin, 0.0], [-sin, cos, 0.0], [x, y, 1.0]])
        near = (self._boxes < (world @ _EXTENT).max(axis=0) + margin).all(axis=1)
        if not near.any():
            return None
        kept = np.flatnonzero(near)
        scene = _compile(obj, [self.obstacles[i] for i in kept], [self._covered[i] for i in kept])
        return scene, _pass(scene, world, cos, sin, x, y)

    def contacts(self, obj: Polygon, q, threshold: float = CONTACT_DISTANCE) -> Contacts:
        """The contacts of the object at pose q with signed distance < threshold."""
        posed = self._fresh_pass(obj, q, threshold + GEOMETRY_EPS)
        if posed is None:
            return Contacts.empty()
        scene, p = posed
        points, normals, distances = _edge_contacts(scene, p, threshold)
        corners = _corner_contacts(scene, p, threshold)
        if corners is not None:
            points, normals, distances = (np.concatenate(pair) for pair in zip((points, normals, distances), corners))
        return _merged(points, normals, distances)
