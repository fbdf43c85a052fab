"""Polygons: the Polygon type with its derived edge arrays, the checks of task-file outlines, and box helpers.

Conventions (docs/design.md): vertices are kept as given, in either orientation; edge k of a polygon joins vertex k
and vertex k+1 (mod N); a box [width, height] is centred on the origin with edge 0 at the bottom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike

from cmg_ompl import se2
from cmg_ompl.tolerances import GEOMETRY_EPS


def _readonly(values) -> np.ndarray:
    """A read-only float copy of values."""
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The z-component u_x v_y - u_y v_x of 2-D vectors (broadcast over leading axes)."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _signed_area(vertices: np.ndarray) -> float:
    """Shoelace formula: (1/2) sum_k v_k x v_{k+1}; positive for counter-clockwise vertices."""
    return 0.5 * float(cross(vertices, np.roll(vertices, -1, axis=0)).sum())


def _is_simple(vertices: np.ndarray) -> bool:
    """True when the closed outline touches or crosses itself nowhere but at consecutive edges' shared vertices."""
    return bool(shapely.is_simple(shapely.LinearRing(vertices)))


def polygon_problems(vertices: ArrayLike) -> str | None:
    """None if the vertices form a simple polygon with area > 0, else the fault as text."""
    array = np.asarray(vertices, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        return "polygon vertices must be [x, y] pairs"
    if len(array) < 3:
        return "polygon needs at least 3 vertices"
    if not np.all(np.isfinite(array)):
        return "polygon vertices must be finite"
    gaps = np.linalg.norm(array[:, None, :] - array[None, :, :], axis=2)
    first, second = np.nonzero(np.triu(gaps <= GEOMETRY_EPS, 1))
    if len(first):
        return f"repeated vertex {second[0]} (same as vertex {first[0]})"
    if np.linalg.svd(array - array.mean(axis=0), compute_uv=False)[-1] <= GEOMETRY_EPS:
        return "polygon has zero area"  # all vertices on one line
    if abs(_signed_area(array)) <= GEOMETRY_EPS:
        return "polygon has zero area" if _is_simple(array) else "polygon is self-intersecting"
    if not _is_simple(array):
        return "polygon is self-intersecting"
    return None


def box_vertices(width: float, height: float) -> np.ndarray:
    """The box centred on the origin: (-w/2,-h/2), (w/2,-h/2), (w/2,h/2), (-w/2,h/2); edge 0 is the bottom."""
    w, h = width / 2.0, height / 2.0
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]])


def aabb_vertices(xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
    """The axis-aligned box [xmin, xmax] x [ymin, ymax], counter-clockwise from (xmin, ymin)."""
    return np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])


@dataclass(frozen=True, eq=False)
class Polygon:
    """A polygon with its vertices as given (either orientation, convex or not) and its derived edge arrays.

    Construction rejects vertices that leave the derived arrays undefined (fewer than 3, non-finite, a
    zero-length edge, zero area) with ValueError; a self-intersecting outline is accepted but not `is_simple`.
    """

    vertices: np.ndarray
    signed_area: float = field(init=False, repr=False)
    area: float = field(init=False, repr=False)
    ccw: bool = field(init=False, repr=False)
    edge_starts: np.ndarray = field(init=False, repr=False)
    edge_ends: np.ndarray = field(init=False, repr=False)
    edge_lengths: np.ndarray = field(init=False, repr=False)
    edge_directions: np.ndarray = field(init=False, repr=False)
    outward_normals: np.ndarray = field(init=False, repr=False)
    inward_normals: np.ndarray = field(init=False, repr=False)
    convex: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        vertices = _readonly(self.vertices)
        if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) < 3:
            raise ValueError(f"polygon needs at least 3 [x, y] vertices, got shape {vertices.shape}")
        if not np.all(np.isfinite(vertices)):
            raise ValueError("polygon vertices must be finite")
        ends = np.roll(vertices, -1, axis=0)
        vectors = ends - vertices
        lengths = np.hypot(vectors[:, 0], vectors[:, 1])
        if np.any(lengths <= GEOMETRY_EPS):
            raise ValueError("repeated vertex: polygon has a zero-length edge")
        signed_area = _signed_area(vertices)
        if abs(signed_area) <= GEOMETRY_EPS:
            raise ValueError("polygon has zero area")
        directions = vectors / lengths[:, None]
        orientation = 1.0 if signed_area > 0.0 else -1.0
        outward = orientation * np.column_stack([directions[:, 1], -directions[:, 0]])
        turns = orientation * cross(directions, np.roll(directions, -1, axis=0))
        values = {
            "vertices": vertices,
            "signed_area": signed_area,
            "area": abs(signed_area),
            "ccw": bool(signed_area > 0.0),
            "edge_starts": vertices,
            "edge_ends": _readonly(ends),
            "edge_lengths": _readonly(lengths),
            "edge_directions": _readonly(directions),
            "outward_normals": _readonly(outward),
            "inward_normals": _readonly(-outward),
            "convex": bool(np.all(turns >= -GEOMETRY_EPS)),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @staticmethod
    def box(width: float, height: float) -> Polygon:
        """The box centred on the origin (box_vertices)."""
        return Polygon(box_vertices(width, height))

    @staticmethod
    def aabb(xmin: float, ymin: float, xmax: float, ymax: float) -> Polygon:
        """The axis-aligned box [xmin, xmax] x [ymin, ymax] (aabb_vertices)."""
        return Polygon(aabb_vertices(xmin, ymin, xmax, ymax))

    def posed(self, q: ArrayLike) -> np.ndarray:
        """The world vertices R(theta) v + (x, y) at pose q."""
        return se2.to_world_arrays(q, self.vertices)

    def travel(self, xi: ArrayLike) -> float:
        """The longest path of a vertex under the body twist xi = (vx, vy, omega): the largest speed
        |(vx - omega y, vy + omega x)| of a vertex (x, y), constant along the motion."""
        vx, vy, omega = (float(c) for c in xi)
        return max(math.hypot(vx - omega * py, vy + omega * px) for px, py in self.vertices.tolist())

    def is_simple(self) -> bool:
        """True when the outline does not touch or cross itself."""
        return _is_simple(self.vertices)
