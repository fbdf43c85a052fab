"""The parts of eq. 5 for one contact mode (conventions and mode constraints: mechanics): the force columns of the
fingers and environment contacts, the mode's velocity rows, and the two QPs they make on their own, the least
forces that supply a wrench and the twist closest to a desired one. The planes (planes.py) combine them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .contact_models import FingerModel, coulomb_columns, coulomb_row
from .contacts import Pair
from .modes import Mode, contact_rows
from .qp import solve
from .qp.problem import QP, assemble
from .tolerances import QP_RESIDUAL

_SEPARATE, _FIXED, _RIGHT = Mode.SEPARATE, Mode.FIXED, Mode.RIGHT
"""The modes as module globals: the QP assembly compares modes per contact, and looking a member up on the enum
class costs about ten global loads (Python 3.11)."""

_MODES = frozenset(Mode)


@dataclass(frozen=True, eq=False)
class Solution:
    """The outcome of a mechanics QP; forces are (normal, tangential) per contact, fingers then environment."""

    feasible: bool
    v: np.ndarray | None
    finger_forces: np.ndarray | None
    env_forces: np.ndarray | None


INFEASIBLE = Solution(False, None, None, None)


class Forces(NamedTuple):
    """Contact forces as amounts alpha >= 0 of k force columns, with friction and finger limits G alpha <= h
    (the friction rows are homogeneous, h = 0), as Python lists."""

    matrix: list[float]  # (3 + m) x k, by rows: the wrench on the object per unit of each column, then G
    weight: list[float]  # |lambda|^2 per unit^2 of each column
    h: list[float]
    owners: list[tuple[int, float, float]]  # per column: 2 * its contact (its index in split), normal, tangential
    n_contacts: int
    limited: list[tuple[int, float]]  # (column f_n, limit) of each finger limit row, whose single coefficient is 1

    def row(self, i: int) -> list[float]:
        """Row i of matrix: 0-2 the wrench components, then the rows of G."""
        k = len(self.weight)
        return self.matrix[i * k:(i + 1) * k]

    @property
    def wrench(self) -> np.ndarray:
        """The (3, k) wrench matrix."""
        return np.array(self.matrix[:3 * len(self.weight)], dtype=float).reshape(3, len(self.weight))

    @property
    def G(self) -> np.ndarray:
        """The (m, k) matrix of the friction and limit rows."""
        return np.array(self.matrix[3 * len(self.weight):], dtype=float).reshape(len(self.h), len(self.weight))


def force_model(finger: FingerModel, mu_env: float, fingers: Sequence[Pair], env: Sequence[Pair],
                modes: Sequence[Mode]) -> Forces:
    """The force columns of the fingers (the finger model's) then of the environment contacts (Coulomb, in their
    modes): column (c_n, c_t, c_m) applies the wrench (u, p x u + c_m) with u = c_n n + c_t t, t = (n_y, -n_x)."""
    finger_columns, finger_rows, cone = finger.columns, finger.rows, (coulomb_row(mu_env),)
    contacts = ([(p, n, finger_columns, finger_rows) for p, n in fingers]
                + [(p, n, coulomb_columns(m, mu_env), cone if m == _FIXED else ()) for (p, n), m in zip(env, modes)])
    wx, wy, wm, weight, owners = [], [], [], [], []
    entries, bounds, limits = [], [], []  # G's rows as (first column, (column, coefficient) pairs), h, limits
    for i, ((px, py), (nx, ny), columns, rows) in enumerate(contacts):
        first = len(weight)
        for cn, ct, cm in columns:
            ux, uy = cn * nx + ct * ny, cn * ny - ct * nx
            wx.append(ux)
            wy.append(uy)
            wm.append(px * uy - py * ux + cm if cm else px * uy - py * ux)  # no + 0.0: it would turn -0.0 into 0.0
            weight.append(cn * cn + ct * ct + cm * cm)
            owners.append((2 * i, cn, ct))
        for row in rows:
            entries.append((first, row.entries))
            bounds.append(row.bound)
            if row.limit:
                limits.append((first, row.bound))
    k = len(weight)
    matrix = wx + wy + wm + [0.0] * (len(bounds) * k)
    for row, (first, row_entries) in enumerate(entries, start=3):
        start = row * k + first
        for column, value in row_entries:
            matrix[start + column] = value
    return Forces(matrix, weight, bounds, owners, len(contacts), limits)


class VelocityRows(NamedTuple):
    """The mode's velocity constraints on v: the rows of A then of G, flattened (3 numbers per row), with A v = b
    and G v <= h."""

    rows: list[float]
    b: list[float]
    h: list[float]


def velocity_rows(env: Sequence[Pair], distances: Sequence[float], modes: Sequence[Mode]) -> VelocityRows:
    """The mode's velocity constraints A v = b and G v <= h, from each contact's rows a, b (modes.contact_rows)."""
    A, b, G, h = [], [], [], []
    for (p, n), d, mode in zip(env, distances, modes):
        normal, tangent = contact_rows(p, n)
        if mode == _SEPARATE:
            G += [-c for c in normal]  # a.v >= -d
            h.append(d)
            continue
        A += normal  # a.v = -d
        b.append(-d)
        if mode == _FIXED:
            A += tangent  # b.v = 0
            b.append(0.0)
        elif mode == _RIGHT:
            G += [-c for c in tangent]  # b.v >= 0
            h.append(0.0)
        else:
            G += tangent  # left: b.v <= 0
            h.append(0.0)
    return VelocityRows(A + G, b, h)


def check_modes(env: Sequence[Pair], modes: Sequence[Mode]) -> None:
    """Raise ValueError unless there is one known mode per environment contact."""
    if len(modes) != len(env) or any(m not in _MODES for m in modes):
        raise ValueError(f"need one mode of {', '.join(Mode)} per environment contact, got {tuple(modes)}")


def split(forces: Forces, alpha: list[float], n_fingers: int) -> tuple[np.ndarray, np.ndarray]:
    """(finger_forces, env_forces) as (normal, tangential) rows from the column amounts alpha."""
    per_contact = [0.0] * (2 * forces.n_contacts)
    for (j, cn, ct), amount in zip(forces.owners, alpha):
        per_contact[j] += cn * amount
        per_contact[j + 1] += ct * amount
    pairs = np.array(per_contact, dtype=float).reshape(-1, 2)
    return pairs[:n_fingers], pairs[n_fingers:]


def force_qp(forces: Forces, target) -> QP:
    """min |lambda|^2 over amounts alpha >= 0 of the (k > 0) force columns with wrenches summing to target."""
    return assemble(forces.weight, [0.0] * len(forces.weight), forces.matrix, list(target), forces.h, 0)


def least_forces(forces: Forces, target: ArrayLike, solver: str) -> np.ndarray | None:
    """min |lambda|^2 over the force columns whose wrenches sum to target (3 numbers), or None if none do."""
    if not forces.weight:
        largest = max(abs(c) for c in target)
        return np.zeros(0) if largest <= QP_RESIDUAL * (1.0 + largest) else None
    return solve(force_qp(forces, target), solver)


def velocity_qp(v_desired: np.ndarray, velocity: VelocityRows) -> QP:
    """min |v - v_d|^2 s.t. A v = b, G v <= h (at least one row)."""
    return assemble([1.0, 1.0, 1.0], [-c for c in v_desired.tolist()], velocity.rows, velocity.b, velocity.h, 3)


def project_velocity(v_desired: np.ndarray, velocity: VelocityRows, solver: str) -> np.ndarray | None:
    """The Euclidean projection of v_d onto {v : A v = b, G v <= h}, or None if that set is empty."""
    if not velocity.rows:
        return v_desired.copy()
    return solve(velocity_qp(v_desired, velocity), solver)
