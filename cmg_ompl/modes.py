"""Contact-mode enumeration for planar quasistatic contact (docs/original_code.md §2.5).

A body twist v = (vx, vy, w) moves a point p with velocity (vx - w p_y, vy + w p_x). At a contact with point p
and unit normal n (into the object), tangent t = (n_y, -n_x), the normal and tangential velocities are

    a . v,  a = (n_x, n_y, p_x n_y - p_y n_x)        b . v,  b = (t_x, t_y, p_x t_y - p_y t_x).

A contact separates if a . v > 0; otherwise a . v = 0 and it is fixed (b . v = 0), slides right (b . v > 0) or
left (b . v < 0). The modes are therefore the sign vectors sign(H v), H = [A; B], over the twists with A v >= 0:
the faces of the central plane arrangement {a_i, b_i} in R^3 inside the non-penetration cone.

A central arrangement in R^3 is an arrangement of great circles on the unit sphere. With two or more distinct
circles every face touches a vertex (a point on two or more circles), and the faces touching a vertex u are
read off the circles through u: near u they are lines through the origin of u's tangent plane, so the faces
there are the rays and sectors of that line arrangement, with the other circles' signs fixed at sign(h . u).
The faces at -u are the negated faces at u. This makes the enumeration exact and O(n^2) vertices.
"""

from __future__ import annotations

import itertools
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from cmg_ompl.tolerances import GEOMETRY_EPS



class Mode(str, Enum):
    """An environment contact's mode (docs/design.md, "Conventions"): separating, sticking, or sliding "right" (the
    object's contact point moves along +t = (n_y, -n_x) relative to the environment) or "left" (along -t). A str: a
    member equals its value, and json writes it as that value."""

    SEPARATE = "separate"
    FIXED = "fixed"
    LEFT = "left"
    RIGHT = "right"

    def __str__(self) -> str:
        """The value ("fixed", not "Mode.FIXED"), as in messages."""
        return self.value


MODE_BY_CODE = (Mode.SEPARATE, Mode.FIXED, Mode.RIGHT, Mode.LEFT)
"""The mode of each mode code 0..3; modes are returned sorted by these codes."""

_TANGENT_CODE = np.array([3, 1, 2])
"""Mode code of a touching contact, indexed by sign(b . v) + 1: left, fixed, right."""

_TWO_LINE_FACES = np.array(list(itertools.product((-1, 0, 1), repeat=2)), dtype=np.int8)
"""Two transversal lines through the origin of a plane: all 9 sign pairs occur (origin, 4 rays, 4 sectors)."""


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x cross y over the last axis (broadcast); np.cross is slow on small arrays."""
    return np.stack(
        [
            x[..., 1] * y[..., 2] - x[..., 2] * y[..., 1],
            x[..., 2] * y[..., 0] - x[..., 0] * y[..., 2],
            x[..., 0] * y[..., 1] - x[..., 1] * y[..., 0],
        ],
        axis=-1,
    )


def _normalized(x: np.ndarray) -> np.ndarray:
    """Rows of x scaled to unit length."""
    return x / np.sqrt(np.einsum("...i,...i->...", x, x))[..., None]


def contact_rows(point, normal) -> tuple[list[float], list[float]]:
    """The rows a, b of one contact (plain floats): a . v its normal, b . v its tangential velocity."""
    (px, py), (nx, ny) = point, normal
    return [nx, ny, px * ny - py * nx], [ny, -nx, px * -nx - py * ny]  # t = (n_y, -n_x)


def velocity_rows(points: ArrayLike, normals: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Rows A, B (n, 3) with a_i . v the normal and b_i . v the tangential velocity of contact i (contact_rows)."""
    rows = [contact_rows(p, n) for p, n in zip(np.asarray(points, dtype=float).reshape(-1, 2).tolist(),
                                                np.asarray(normals, dtype=float).reshape(-1, 2).tolist())]
    return (np.array([a for a, _ in rows], dtype=float).reshape(-1, 3),
            np.array([b for _, b in rows], dtype=float).reshape(-1, 3))


def distinct_circles(planes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge parallel planes h_k (m, 3) into distinct unit circle normals c (r, 3).

    Returns (c, circle, orientation) with h_k / |h_k| = orientation_k * c[circle_k]; two planes are parallel when
    the sine of their angle is below GEOMETRY_EPS.
    """
    h = _normalized(planes)
    cross = _cross(h[:, None, :], h[None, :, :])
    sines = np.sqrt(np.einsum("jki,jki->jk", cross, cross))
    first_parallel = np.argmax(sines < GEOMETRY_EPS, axis=1)
    ids, circle = np.unique(first_parallel, return_inverse=True)
    c = h[ids]
    orientation = np.sign(np.einsum("ij,ij->i", h, c[circle])).astype(np.int8)
    return c, circle, orientation


def _simple_vertex_faces(base: np.ndarray, incidence: np.ndarray) -> np.ndarray:
    """Faces at vertices on exactly two circles: base signs with those two entries set to every sign pair."""
    count, k = len(base), len(_TWO_LINE_FACES)
    on = np.nonzero(incidence)[1].reshape(count, 2)
    faces = np.repeat(base, k, axis=0)
    rows = np.arange(count * k)
    faces[rows, np.repeat(on[:, 0], k)] = np.tile(_TWO_LINE_FACES[:, 0], count)
    faces[rows, np.repeat(on[:, 1], k)] = np.tile(_TWO_LINE_FACES[:, 1], count)
    return faces


def _vertex_faces(circles: np.ndarray, u: np.ndarray, base: np.ndarray, incidence: np.ndarray) -> np.ndarray:
    """Faces at a vertex u on any number of circles.

    Circle c through u is the line along c x u in the tangent plane at u, at angle phi_c (mod pi) in a basis
    (e1, e2) of that plane. Sorting the 2k rays phi_c, phi_c + pi gives the cyclic order; the rays and the
    bisectors w of consecutive rays are the 1- and 2-faces, with signs sign(c . w) and 0 for the ray's own line.
    """
    on = np.flatnonzero(incidence)
    c = circles[on]
    e1 = _normalized(_cross(u, np.eye(3)[np.argmin(np.abs(u))]))
    e2 = _cross(u, e1)
    tangents = _cross(c, u)
    phi = np.arctan2(tangents @ e2, tangents @ e1) % np.pi
    order = np.argsort(phi)
    ray_angle = np.concatenate([phi[order], phi[order] + np.pi])
    ray_line = np.concatenate([order, order])
    sector_angle = (ray_angle + np.append(ray_angle[1:], ray_angle[0] + 2.0 * np.pi)) / 2.0

    def signs(angles: np.ndarray) -> np.ndarray:
        w = np.outer(np.cos(angles), e1) + np.outer(np.sin(angles), e2)
        return np.sign(w @ c.T).astype(np.int8)

    ray_signs = signs(ray_angle)
    ray_signs[np.arange(len(ray_line)), ray_line] = 0
    local = np.vstack([ray_signs, signs(sector_angle), np.zeros((1, len(on)), dtype=np.int8)])
    faces = np.repeat(base[None, :], len(local), axis=0)
    faces[:, on] = local
    return faces


def circle_faces(circles: np.ndarray) -> np.ndarray:
    """Sign vectors sign(c v) of distinct unit circle normals c (r, 3): every v in R^3 is represented, some more than once.

    One vertex of each antipodal pair is visited (the faces at -u are the negated faces at u); a vertex on
    circles j < k < ... is taken from the pair (j, k) of its two lowest circles only.
    """
    r = len(circles)
    if r == 1:
        return np.array([[-1], [0], [1]], dtype=np.int8)
    j, k = np.triu_indices(r, 1)
    u = _normalized(_cross(circles[j], circles[k]))
    dots = u @ circles.T
    incidence = np.abs(dots) < GEOMETRY_EPS
    pairs = np.arange(len(u))
    incidence[pairs, j] = True
    incidence[pairs, k] = True
    first = np.cumsum(incidence, axis=1)[pairs, k] == 2
    u, dots, incidence = u[first], dots[first], incidence[first]
    base = np.where(incidence, 0, np.sign(dots)).astype(np.int8)
    simple = incidence.sum(axis=1) == 2
    faces = [np.zeros((1, r), dtype=np.int8), _simple_vertex_faces(base[simple], incidence[simple])]
    faces += [_vertex_faces(circles, u[i], base[i], incidence[i]) for i in np.flatnonzero(~simple)]
    half = np.vstack(faces)
    return np.vstack([half, -half])


def plane_faces(planes: np.ndarray) -> np.ndarray:
    """Sign vectors sign(H v) of the nonzero rows of H (m, 3): every v in R^3 is represented, some more than once."""
    circles, circle, orientation = distinct_circles(planes)
    return circle_faces(circles)[:, circle] * orientation


def sign_vectors(planes: ArrayLike) -> np.ndarray:
    """All sign vectors sign(H v), v in R^3, of the central arrangement of the nonzero rows of H (m, 3), unique."""
    return np.unique(plane_faces(np.asarray(planes, dtype=float)), axis=0)


def enumerate_modes(points: ArrayLike, normals: ArrayLike) -> list[tuple[Mode, ...]]:
    """Every kinematically feasible mode of the contacts (points, normals in one frame), sorted.

    A mode is the sign vector of a twist v with A v >= 0: "separate" where a_i . v > 0, else "fixed", "right"
    or "left" by the sign of b_i . v. All-fixed (v = 0) is always included; all-separate when some v has
    A v > 0. Sorted lexicographically by the codes of MODE_BY_CODE. No contacts gives the single empty mode.
    """
    a, b = velocity_rows(points, normals)
    n = len(a)
    if n == 0:
        return [()]
    signs = plane_faces(np.vstack([a, b]))
    normal, tangent = signs[:, :n], signs[:, n:]
    admissible = np.all(normal >= 0, axis=1)
    codes = np.where(normal > 0, 0, _TANGENT_CODE[tangent + 1])[admissible]
    return [tuple(MODE_BY_CODE[c] for c in row) for row in np.unique(codes, axis=0)]
