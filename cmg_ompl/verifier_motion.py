"""The verifier's kinematics of one motion step, its own maths on numpy: where the interpolation of a constant-twist
motion is sampled, the contact velocities of a body twist, and the contact behaviour they imply (the verifier's module
docstring, whose names these are)."""

from __future__ import annotations

import math

import numpy as np

from .modes import Mode

INTERPOLATION_SPACING = 0.01
"""Largest eq. 8 path length (w_r = 1) between two penetration samples of a motion."""

MIN_INTERPOLATION_SAMPLES = 4
"""Fewest interior samples of a motion's interpolation."""

VELOCITY_ABSOLUTE = 1e-5
"""Absolute part of the contact-velocity tolerance (per step): above the planner QP's constraint residual
(QP_RESIDUAL = 1e-6 relative to 1 + its largest bound)."""

VELOCITY_RELATIVE = 1e-3
"""Part of the contact-velocity tolerance proportional to the step's twist length |xi|."""


def interpolation_times(xi: np.ndarray) -> np.ndarray:
    """The interior sample times i / n of a motion with twist xi (module docstring)."""
    length = float(np.hypot(xi[0], xi[1]) + abs(xi[2]))
    n = max(MIN_INTERPOLATION_SAMPLES + 1, math.ceil(length / INTERPOLATION_SPACING))
    return np.arange(1, n) / n


def contact_velocities(points: np.ndarray, normals: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vn, vt) of the object's material points p under the body twist xi: u = (vx - w p_y, vy + w p_x),
    vn = u . n, vt = u . t with t = (n_y, -n_x) (object frame)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    normals = np.asarray(normals, dtype=float).reshape(-1, 2)
    u = xi[:2] + xi[2] * np.column_stack([-points[:, 1], points[:, 0]])
    tangents = np.column_stack([normals[:, 1], -normals[:, 0]])
    return np.einsum("ij,ij->i", u, normals), np.einsum("ij,ij->i", u, tangents)


def infer_modes(vn: np.ndarray, vt: np.ndarray, distances: np.ndarray, tol: float) -> tuple[Mode, ...]:
    """Each contact's behaviour: "separate" if vn > max(0, -d) + tol, else "right" if vt > tol, "left" if
    vt < -tol, "fixed" otherwise."""
    modes = []
    for normal, tangential, d in zip(vn.tolist(), vt.tolist(), np.asarray(distances).tolist()):
        if normal > max(0.0, -d) + tol:
            modes.append(Mode.SEPARATE)
        elif tangential > tol:
            modes.append(Mode.RIGHT)
        elif tangential < -tol:
            modes.append(Mode.LEFT)
        else:
            modes.append(Mode.FIXED)
    return tuple(modes)


def velocity_tolerance(xi: np.ndarray) -> float:
    """VELOCITY_ABSOLUTE + VELOCITY_RELATIVE |xi|."""
    return VELOCITY_ABSOLUTE + VELOCITY_RELATIVE * float(np.linalg.norm(xi))
