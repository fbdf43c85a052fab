"""SE(2) helpers: poses q = (x, y, theta), body twists xi = (vx, vy, omega).

A pose maps object-frame points p to world points R(theta) p + (x, y). A body twist integrated for unit
time from q reaches q * exp(xi) (paper eq. 7). Points and vectors go in and out as (x, y) rows of plain floats,
which beat numpy on the handful of contacts and fingers of a step; to_world_arrays gives to_world's points as an
array.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

_SMALL_ANGLE = 1e-9
"""Below this |omega| (radians) exp and log use their series: sin(w) / w and (1 - cos w) / w lose their digits."""


def floats(q: ArrayLike) -> list[float]:
    """The components of a pose or twist as Python floats (scalar maths on them beats numpy on 3 numbers)."""
    return q.tolist() if isinstance(q, np.ndarray) else [float(v) for v in q]


def wrap_angle(a: ArrayLike):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def rotation(theta: float) -> np.ndarray:
    """The 2x2 rotation matrix R(theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_world(q: ArrayLike, rows: ArrayLike) -> list[tuple[float, float]]:
    """World coordinates R(theta) p + t of the object-frame points p, given and returned as (x, y) rows."""
    x, y, t = floats(q)
    c, s = math.cos(t), math.sin(t)
    return [(x + c * px - s * py, y + s * px + c * py) for px, py in rows]


def to_world_arrays(q: ArrayLike, points: ArrayLike) -> np.ndarray:
    """to_world's points as an array of the shape (..., 2) of `points`."""
    points = np.asarray(points, dtype=float)
    return np.reshape(to_world(q, points.reshape(-1, 2).tolist()), points.shape)


def _turned_rows(rows, c: float, s: float, dx: float = 0.0, dy: float = 0.0) -> list[tuple[float, float]]:
    """R (v - d) for the (vx, vy) rows v, R = [[c, -s], [s, c]], d = (dx, dy)."""
    return [(c * (vx - dx) - s * (vy - dy), s * (vx - dx) + c * (vy - dy)) for vx, vy in rows]


def to_object(q: ArrayLike, rows: ArrayLike) -> list[tuple[float, float]]:
    """Object-frame coordinates R(theta)^T (p - t) of the world points p, given and returned as (x, y) rows."""
    x, y, t = floats(q)
    return _turned_rows(rows, math.cos(t), -math.sin(t), x, y)


def rotate(theta: float, rows: ArrayLike) -> list[tuple[float, float]]:
    """The free vectors R(theta) v, given and returned as (x, y) rows."""
    return _turned_rows(rows, math.cos(theta), math.sin(theta))


def _exp(vx: float, vy: float, w: float) -> tuple[float, float]:
    """The translation V(w) (vx, vy) of exp(vx, vy, w)."""
    if abs(w) < _SMALL_ANGLE:
        a, b = 1.0 - w * w / 6.0, w / 2.0
    else:
        a, b = math.sin(w) / w, (1.0 - math.cos(w)) / w
    return a * vx - b * vy, b * vx + a * vy


def _log(x: float, y: float, t: float, wrap: bool) -> np.ndarray:
    """log of the pose (x, y, t); see log."""
    w = (t + math.pi) % (2.0 * math.pi) - math.pi if wrap else t
    half = 0.5 * w
    a = 1.0 - half * half / 3.0 if abs(w) < _SMALL_ANGLE else half / math.tan(half)
    return np.array([a * x + half * y, -half * x + a * y, w])


def compose(q1: ArrayLike, q2: ArrayLike) -> np.ndarray:
    """The pose q1 * q2: first q1, then q2 expressed in q1's frame."""
    x1, y1, t1 = floats(q1)
    x2, y2, t2 = floats(q2)
    c, s = math.cos(t1), math.sin(t1)
    return np.array([x1 + c * x2 - s * y2, y1 + s * x2 + c * y2, t1 + t2])


def inverse(q: ArrayLike) -> np.ndarray:
    """The pose q^-1 with q * q^-1 = identity."""
    x, y, t = floats(q)
    c, s = math.cos(t), math.sin(t)
    return np.array([-c * x - s * y, s * x - c * y, -t])


def exp(xi: ArrayLike) -> np.ndarray:
    """The pose reached from the identity by the body twist xi in unit time: translation V(w) (vx, vy) with
    V(w) = [[sin w, cos w - 1], [1 - cos w, sin w]] / w."""
    vx, vy, w = floats(xi)
    return np.array([*_exp(vx, vy, w), w])


def log(q: ArrayLike, wrap: bool = True) -> np.ndarray:
    """The twist xi with exp(xi) = q (the inverse of exp): V(w)^-1 = [[a, w/2], [-w/2, a]], a = (w/2) cot(w/2);
    omega = wrap(theta) in [-pi, pi), or theta itself when wrap is False (then not a nonzero multiple of 2 pi)."""
    return _log(*floats(q), wrap)


def body_twist(q_from: ArrayLike, q_to: ArrayLike, wrap: bool = True) -> np.ndarray:
    """The body twist xi with q_from * exp(xi) = q_to, rotating the short way (or by theta_to - theta_from
    exactly when wrap is False): log(q_from^-1 q_to), q_from^-1 q_to = (R(theta_from)^T dp, dtheta)."""
    x1, y1, t1 = floats(q_from)
    x2, y2, t2 = floats(q_to)
    c, s = math.cos(t1), math.sin(t1)
    dx, dy = x2 - x1, y2 - y1
    return _log(c * dx + s * dy, -s * dx + c * dy, t2 - t1, wrap)


def step(q: ArrayLike, xi: ArrayLike) -> np.ndarray:
    """Integrate the body twist xi from q for unit time: q * exp(xi)."""
    x, y, t = floats(q)
    vx, vy, w = floats(xi)
    dx, dy = _exp(vx, vy, w)
    c, s = math.cos(t), math.sin(t)
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, t + w])


def world_velocity(q: ArrayLike, xi: ArrayLike) -> np.ndarray:
    """(xdot, ydot, thetadot) of the pose when the body twist xi acts at q."""
    q = np.asarray(q, dtype=float)
    xi = np.asarray(xi, dtype=float)
    v = rotation(q[2]) @ xi[:2]
    return np.array([v[0], v[1], xi[2]])


def interpolate(q1: ArrayLike, q2: ArrayLike, t: float) -> np.ndarray:
    """The pose a fraction t along the constant-twist motion from q1 to q2."""
    return step(q1, t * body_twist(q1, q2))


def distance(q1: ArrayLike, q2: ArrayLike, w_r: float = 1.0):
    """Paper eq. 8: ||(dx, dy)|| + w_r |wrap(dtheta)|, broadcast over leading axes (a float for two poses)."""
    delta = np.asarray(q1, dtype=float) - np.asarray(q2, dtype=float)
    d = np.hypot(delta[..., 0], delta[..., 1]) + w_r * np.abs(wrap_angle(delta[..., 2]))
    return float(d) if d.ndim == 0 else d
