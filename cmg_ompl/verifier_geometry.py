"""The verifier's own geometry, built on shapely: penetration depth, environment contacts, finger clearance, and the
SE(2) maths of poses, twists and interpolation (in complex numbers).

Nothing here comes from the planner's geometry (cmg_ompl.contacts, cmg_ompl.polygons' derived arrays, cmg_ompl.se2):
it reads the raw vertices of the task's object and obstacles and recomputes everything, slowly and plainly, so that
a fault in the planner's fast paths cannot hide itself from the verifier. Work is done in the object frame: the
obstacles are carried there by the inverse pose, p -> R(theta)^T (p - t); depths and distances do not change.

Penetration is the minimum translation distance (MTD) per obstacle, the largest over obstacles (`penetration`).
Contacts follow the rules stated in cmg_ompl.contacts' module docstring, restated at `contacts`.
"""

from __future__ import annotations

import cmath
import math
import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
import shapely

from .problem import Problem
from .tolerances import CONTACT_DISTANCE, CONTACT_MERGE, FINGER_CLEARANCE, GEOMETRY_EPS

COVER_OFFSET = 1e-7
"""An obstacle edge is covered when the edge, moved this far outward, lies inside the union of the other obstacles."""

INTERIORS_MEET = "T********"
"""The DE-9IM pattern of two polygons whose interiors share a point."""

ORIGIN = shapely.Point(0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Outline:
    """A polygon's vertices (k, 2) in their given order, edge j from vertex j to vertex j + 1 (mod k); its unit
    outward normals (k, 2) and which vertices are strictly convex corners (k,), from the ring's orientation."""

    vertices: np.ndarray
    outward: np.ndarray
    convex: np.ndarray

    @staticmethod
    def of(vertices: ArrayLike) -> Outline:
        """The outline of these vertices: for a counter-clockwise ring the outward normal of the edge along d is
        (d_y, -d_x), and a vertex is a strict convex corner when the turn d_in x d_out exceeds GEOMETRY_EPS (signs
        flipped for a clockwise ring)."""
        vertices = np.asarray(vertices, dtype=float)
        sign = 1.0 if shapely.is_ccw(shapely.linearrings(vertices)) else -1.0
        vectors = np.roll(vertices, -1, axis=0) - vertices
        directions = vectors / np.linalg.norm(vectors, axis=1)[:, None]
        outward = sign * np.column_stack([directions[:, 1], -directions[:, 0]])
        incoming = np.roll(directions, 1, axis=0)
        turns = sign * (incoming[:, 0] * directions[:, 1] - incoming[:, 1] * directions[:, 0])
        return Outline(vertices, outward, turns > GEOMETRY_EPS)

    def moved(self, rotation: np.ndarray, shift: np.ndarray) -> Outline:
        """The outline with every point p taken to p R^T + shift (rows), normals turned alike."""
        return Outline(self.vertices @ rotation.T + shift, self.outward @ rotation.T, self.convex)


@dataclass(frozen=True, eq=False)
class _Scene:
    """A problem's shapes as the verifier keeps them: the object (object frame) and the obstacles (world), each as a
    shapely polygon, its outline and its triangles (k, 3, 2); per obstacle, the mask of its covered edges; the
    obstacles eroded by FINGER_CLEARANCE, as one prepared shape."""

    shape: shapely.Polygon
    outline: Outline
    triangles: np.ndarray
    obstacles: np.ndarray
    obstacle_outlines: tuple[Outline, ...]
    obstacle_triangles: tuple[np.ndarray, ...]
    covered: tuple[np.ndarray, ...]
    eroded: shapely.Geometry


_SCENES: weakref.WeakKeyDictionary[Problem, _Scene] = weakref.WeakKeyDictionary()


def _triangles(shape: shapely.Polygon) -> np.ndarray:
    """The triangles (k, 3, 2) of a constrained Delaunay triangulation of the polygon (shapely >= 2.1): they tile
    it exactly."""
    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(shape))
    return np.array([shapely.get_coordinates(t)[:3] for t in parts])


def _covered(obstacles: np.ndarray, outlines: tuple[Outline, ...]) -> tuple[np.ndarray, ...]:
    """Per obstacle, which edges lie buried in the other obstacles: the edge moved COVER_OFFSET outward lies inside
    their union (a wall's foot on a floor). Nothing can touch such an edge."""
    masks = []
    for i, outline in enumerate(outlines):
        others = shapely.union_all(np.delete(obstacles, i))
        starts = outline.vertices + COVER_OFFSET * outline.outward
        ends = np.roll(outline.vertices, -1, axis=0) + COVER_OFFSET * outline.outward
        pushed = shapely.linestrings(np.stack([starts, ends], axis=1))
        masks.append(np.asarray(shapely.covers(others, pushed), dtype=bool) if len(obstacles) > 1
                     else np.zeros(len(starts), dtype=bool))
    return tuple(masks)


def _scene(problem: Problem) -> _Scene:
    """The problem's scene, built on first use and kept while the problem lives."""
    scene = _SCENES.get(problem)
    if scene is None:
        shape = shapely.Polygon(np.asarray(problem.obj.vertices, dtype=float))
        obstacles = np.array([shapely.Polygon(np.asarray(o.vertices, dtype=float)) for o in problem.obstacles],
                             dtype=object)
        outlines = tuple(Outline.of(o.vertices) for o in problem.obstacles)
        eroded = shapely.union_all(shapely.buffer(obstacles, -FINGER_CLEARANCE)) if len(obstacles) else \
            shapely.Polygon()
        shapely.prepare(eroded)
        scene = _SCENES[problem] = _Scene(shape, Outline.of(problem.obj.vertices), _triangles(shape), obstacles,
                                          outlines, tuple(_triangles(o) for o in obstacles),
                                          _covered(obstacles, outlines), eroded)
    return scene


# ---- poses, in complex numbers: the point (x, y) is z = x + iy, the pose q = (x, y, theta) maps z to e^(i theta) z + t
def wrap(angle: float) -> float:
    """The angle minus the nearest multiple of 2 pi, in [-pi, pi]."""
    return math.remainder(float(angle), 2.0 * math.pi)


def to_world(q: ArrayLike, points: ArrayLike) -> np.ndarray:
    """The world points (k, 2) of the object-frame points: e^(i theta) p + t."""
    x, y, theta = (float(v) for v in q)
    z = np.asarray(points, dtype=float).reshape(-1, 2) @ np.array([1.0, 1j])
    world = cmath.exp(1j * theta) * z + complex(x, y)
    return np.column_stack([world.real, world.imag])


def _arc(omega: float) -> complex:
    """(e^(i omega) - 1) / (i omega), 1 at omega = 0: the displacement of a unit body velocity turning at omega."""
    return (cmath.exp(1j * omega) - 1.0) / (1j * omega) if abs(omega) > 1e-12 else complex(1.0, omega / 2.0)


def body_twist(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The body twist (vx, vy, omega) that moves pose a to pose b in unit time, turning the short way:
    omega = wrap(theta_b - theta_a) and v = e^(-i theta_a) (t_b - t_a) / arc(omega)."""
    xa, ya, ta = (float(v) for v in a)
    xb, yb, tb = (float(v) for v in b)
    omega = wrap(tb - ta)
    v = cmath.exp(-1j * ta) * complex(xb - xa, yb - ya) / _arc(omega)
    return np.array([v.real, v.imag, omega])


def interpolate(a: ArrayLike, b: ArrayLike, t: float) -> np.ndarray:
    """The pose a fraction t along the constant-twist motion from a to b: translation t_a + e^(i theta_a) arc(t
    omega) t v, angle theta_a + t omega."""
    xa, ya, ta = (float(v) for v in a)
    vx, vy, omega = body_twist(a, b).tolist()
    z = complex(xa, ya) + cmath.exp(1j * ta) * _arc(t * omega) * t * complex(vx, vy)
    return np.array([z.real, z.imag, ta + t * omega])


def _into_object_frame(q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(M, s) such that the world row p goes to the object-frame row p M^T + s = R(theta)^T (p - t)."""
    x, y, theta = (float(v) for v in q)
    c, s = math.cos(theta), math.sin(theta)
    inverse = np.array([[c, s], [-s, c]])
    return inverse, -(inverse @ np.array([x, y]))


def object_inward_normals(problem: Problem) -> np.ndarray:
    """The unit inward normal (k, 2) of each object edge k, in the object frame."""
    return -_scene(problem).outline.outward


# ---- penetration ---------------------------------------------------------------------------------------------------
def minimum_translation_distance(a: np.ndarray, b: np.ndarray, bound: float) -> float:
    """The MTD of two polygons given by triangulations a and b (k, 3, 2) whose interiors meet, knowing MTD <= bound.

    The translations t that make the interiors of A + t and B meet form the Minkowski difference B (+) (-A) (its
    interior), so the MTD is the distance from the origin to its boundary. A and B are unions of triangles, so the
    difference is the union over pairs of triangles (T_b, T_a) of T_b (+) (-T_a), each the convex hull of the nine
    differences b_i - a_j. A piece whose distance to the origin (the distance between T_b and T_a) is at least the
    bound cannot reach the open disc of radius MTD, which the union covers, nor the boundary point closest to the
    origin: it is left out of the union. Exact up to sets of zero area (a slot exactly as wide as the object would
    close up in the union)."""
    differences = (b[:, None, :, None, :] - a[None, :, None, :, :]).reshape(-1, 9, 2)
    pieces = shapely.convex_hull(shapely.multipoints(differences))
    near = pieces[shapely.distance(ORIGIN, pieces) < bound + GEOMETRY_EPS]
    union = shapely.union_all(near)
    if not shapely.contains_xy(union, 0.0, 0.0):
        return 0.0
    return float(shapely.distance(ORIGIN, shapely.boundary(union)))


def _box_bound(a: np.ndarray, b: np.ndarray) -> float:
    """An upper bound on the MTD of point sets a and b with overlapping bounding boxes: the shortest axis-aligned
    shift that takes the boxes apart (then the interiors are apart too)."""
    low_a, high_a = a.reshape(-1, 2).min(axis=0), a.reshape(-1, 2).max(axis=0)
    low_b, high_b = b.reshape(-1, 2).min(axis=0), b.reshape(-1, 2).max(axis=0)
    return float(min((high_a - low_b).min(), (high_b - low_a).min()))


def penetration(problem: Problem, q: ArrayLike) -> float:
    """Penetration depth >= 0 of the object at pose q: per obstacle, the minimum translation distance, the length of
    the shortest translation of the object after which its interior and the obstacle's are disjoint; the largest
    over the obstacles. 0 when apart or touching (interiors disjoint, by shapely's DE-9IM relate)."""
    scene = _scene(problem)
    if not len(scene.obstacles):
        return 0.0
    rotation, shift = _into_object_frame(q)
    moved = shapely.transform(scene.obstacles, lambda points: points @ rotation.T + shift)
    depth = 0.0
    for i in np.flatnonzero(shapely.relate_pattern(scene.shape, moved, INTERIORS_MEET)).tolist():
        triangles = scene.obstacle_triangles[i] @ rotation.T + shift
        depth = max(depth, minimum_translation_distance(scene.triangles, triangles,
                                                        _box_bound(scene.triangles, triangles)))
    return depth


# ---- contacts ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Touches:
    """Environment contacts in the object frame: points (n, 2), unit normals (n, 2) from the environment into the
    object, signed distances (n,) (negative when penetrating)."""

    points: np.ndarray
    normals: np.ndarray
    distances: np.ndarray

    def __len__(self) -> int:
        return len(self.distances)


def _vertex_edge(vertices: Outline, edges: Outline, usable: np.ndarray, threshold: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertex-edge contacts of the vertices of one polygon against the usable edges of the other, as (vertex
    index, edge index, signed distance) arrays (rules at `contacts`).

    For vertex v and edge j from a to b with unit direction d, length l and outward normal n: offset
    s = (v - a) . n, position along u = (v - a) . d, beyond = max(-u, u - l) (> 0 past an end of the segment)."""
    tol = GEOMETRY_EPS
    starts = edges.vertices
    ends = np.roll(starts, -1, axis=0)
    lengths = np.linalg.norm(ends - starts, axis=1)
    directions = (ends - starts) / lengths[:, None]
    relative = vertices.vertices[:, None, :] - starts[None, :, :]
    offset = np.einsum("vek,ek->ve", relative, edges.outward)
    along = np.einsum("vek,ek->ve", relative, directions)
    beyond = np.maximum(-along, along - lengths)
    near = (offset > -tol) & (offset < threshold) & usable
    neighbours_offset = np.minimum(np.roll(offset, 1, axis=0), np.roll(offset, -1, axis=0))
    at_end = (np.abs(beyond) <= tol) & (neighbours_offset >= offset - tol)
    touching = near & ((beyond < -tol) | at_end)
    distances = np.where(touching, offset, np.nan)

    segments = shapely.linestrings(np.stack([starts, ends], axis=1))
    points = shapely.points(vertices.vertices)
    gaps = shapely.distance(points[:, None], segments[None, :])
    ring = shapely.Polygon(edges.vertices)
    nearest = np.where(usable, gaps, np.inf).min(axis=1)
    inside = shapely.contains_xy(ring, vertices.vertices[:, 0], vertices.vertices[:, 1]) & (gaps.min(axis=1) > tol)
    behind = inside[:, None] & usable & (gaps <= nearest[:, None] + tol)
    distances = np.where(behind, -gaps, distances)
    rows, cols = np.nonzero(touching | behind)
    return rows, cols, distances[rows, cols]


def _corner_corner(obj: Outline, obstacle: Outline, usable: np.ndarray, threshold: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Separated convex corner pairs (object vertex i, obstacle vertex j, gap) closer than threshold, each vertex
    past both edges at the other: before the start of the edge leaving that corner, after the end of the edge
    arriving there. An obstacle corner counts only when both its edges are usable (not covered)."""
    tol = GEOMETRY_EPS

    def past_both_edges(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
        leaving = np.roll(corners, -1, axis=0) - corners
        arriving = corners - np.roll(corners, 1, axis=0)
        leaving_length = np.linalg.norm(leaving, axis=1)
        arriving_length = np.linalg.norm(arriving, axis=1)
        before_start = np.einsum("pck,ck->pc", points[:, None] - corners[None], leaving) / leaving_length < -tol
        after_end = (np.einsum("pck,ck->pc", points[:, None] - np.roll(corners, 1, axis=0)[None], arriving)
                     / arriving_length > arriving_length + tol)
        return before_start & after_end

    gaps = np.linalg.norm(obj.vertices[:, None] - obstacle.vertices[None], axis=2)
    real = obstacle.convex & usable & np.roll(usable, 1)
    pairs = (gaps < threshold) & obj.convex[:, None] & real[None, :]
    pairs &= past_both_edges(obj.vertices, obstacle.vertices) & past_both_edges(obstacle.vertices, obj.vertices).T
    rows, cols = np.nonzero(pairs)
    return rows, cols, gaps[rows, cols]


def _merge(points: np.ndarray, normals: np.ndarray, distances: np.ndarray) -> Touches:
    """The contacts with each later duplicate dropped: one whose point and normal are both within CONTACT_MERGE, in
    every coordinate, of a kept contact."""
    keep: list[int] = []
    for j in range(len(distances)):
        if not any(np.all(np.abs(points[j] - points[i]) < CONTACT_MERGE)
                   and np.all(np.abs(normals[j] - normals[i]) < CONTACT_MERGE) for i in keep):
            keep.append(j)
    return Touches(points[keep].reshape(-1, 2), normals[keep].reshape(-1, 2), distances[keep])


def contacts(problem: Problem, q: ArrayLike, threshold: float = CONTACT_DISTANCE) -> Touches:
    """The environment contacts of the object at pose q with signed distance below threshold, in the object frame.

    The rules of cmg_ompl.contacts, for each obstacle (its covered edges take no part):

    - Vertex-edge pairs both ways: an object vertex against an obstacle edge (normal: the obstacle's outward
      normal), an obstacle vertex against an object edge (normal: the object's inward normal). The point is the
      vertex; the signed distance is its offset from the edge's line.
    - A vertex touches an edge when its offset is in (-GEOMETRY_EPS, threshold) and its projection falls on the
      segment: strictly inside it, or on an end (within GEOMETRY_EPS) with both neighbouring vertices of its own
      polygon no deeper behind the edge's line than the vertex itself. Two vertices on one point thus give a
      contact for each of the four edges there whose line keeps the vertex's polygon locally outside.
    - A vertex strictly inside the other polygon (shapely's interior, farther than GEOMETRY_EPS from its boundary)
      also touches that polygon's closest edges (ties within GEOMETRY_EPS all count), at minus its distance.
    - Two strict convex corners closer than threshold, each past both edges of the other's corner, touch at the
      object's vertex along the line joining them (normal from the obstacle's vertex to the object's). An obstacle
      corner with a covered edge is no corner of the environment (a wall's foot on a floor) and touches nothing so.
    - Duplicates (`_merge`) go.
    """
    scene = _scene(problem)
    if not len(scene.obstacles):
        return Touches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    rotation, shift = _into_object_frame(q)
    moved = shapely.transform(scene.obstacles, lambda points: points @ rotation.T + shift)
    obj = scene.outline
    all_edges = np.ones(len(obj.vertices), dtype=bool)
    found_points, found_normals, found_distances = [], [], []
    for i in np.flatnonzero(shapely.distance(scene.shape, moved) < threshold + GEOMETRY_EPS).tolist():
        obstacle = scene.obstacle_outlines[i].moved(rotation, shift)
        usable = ~scene.covered[i]
        rows, cols, distances = _vertex_edge(obj, obstacle, usable[None, :], threshold)
        found_points.append(obj.vertices[rows])
        found_normals.append(obstacle.outward[cols])
        found_distances.append(distances)
        rows, cols, distances = _vertex_edge(obstacle, obj, all_edges[None, :], threshold)
        found_points.append(obstacle.vertices[rows])
        found_normals.append(-obj.outward[cols])
        found_distances.append(distances)
        rows, cols, gaps = _corner_corner(obj, obstacle, usable, threshold)
        found_points.append(obj.vertices[rows])
        found_normals.append((obj.vertices[rows] - obstacle.vertices[cols]) / gaps[:, None])
        found_distances.append(gaps)
    if not found_distances:
        return Touches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    return _merge(np.concatenate(found_points).reshape(-1, 2), np.concatenate(found_normals).reshape(-1, 2),
                  np.concatenate(found_distances))


# ---- finger clearance ----------------------------------------------------------------------------------------------
def square_clear(problem: Problem, centres: ArrayLike, size: float) -> list[bool]:
    """Per world centre (x, y): whether the axis-aligned square of side size there (a point if 0) misses every
    obstacle eroded by FINGER_CLEARANCE (shapely's buffer), that is reaches no point deeper than that inside one."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    half = size / 2.0
    shapes = (shapely.box(centres[:, 0] - half, centres[:, 1] - half, centres[:, 0] + half, centres[:, 1] + half)
              if half > 0.0 else shapely.points(centres))
    return (~shapely.intersects(_scene(problem).eroded, shapes)).tolist()
