"""The plane model: what the plane the object moves in adds to eq. 5 and 6 (maths: mechanics; docs/design.md,
"Planes and fingers"). A plane gives the load, the wrench the contacts must supply (the vertical plane: gravity's
opposite; the tabletop: the table's limit-surface friction at the twist), the support it lends (the table holds a
resting object by itself), and how eq. 5 is solved with the mode's force columns and velocity rows
(contact_qp). A third plane is a third subclass, registered in PLANES under the name task files use.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .contact_qp import (INFEASIBLE, Forces, Solution, VelocityRows, least_forces, project_velocity, split)
from .qp import solve
from .qp.problem import QP, assemble
from .tolerances import QP_RESIDUAL

EPS = 1e-3
"""Weight of the force regularisation eps |lambda|^2 in eq. 5."""


class Constants(Protocol):
    """The constants a plane reads (mechanics.Physics): the weight and the table's limit surface f_max, m_max."""

    weight: float
    ls_force: float
    ls_moment: float


class Plane(ABC):
    """One plane of motion."""

    name: ClassVar[str]
    separable: ClassVar[bool]
    """Whether the load is independent of the twist, so that eq. 5 separates: its twist is the mode's projection of
    v_d whatever the fingers, and its feasibility does not depend on v_d."""
    gravity_in_plane: ClassVar[bool]
    """Whether gravity acts in the plane, so that an object rests on what lies below it."""

    @abstractmethod
    def load_wrench(self, physics: Constants, theta: float, v: ArrayLike | None = None) -> np.ndarray:
        """The body-frame wrench the contacts must supply at angle theta and twist v (None: at rest)."""

    @abstractmethod
    def closest_feasible_velocity(self, physics: Constants, theta: float, forces: Forces, velocity: VelocityRows,
                                  v_desired: np.ndarray, n_fingers: int, solver: str) -> Solution:
        """Eq. 5 with the mode's force columns and velocity rows."""

    def balance(self, physics: Constants, theta: float, forces: Forces, n_fingers: int, solver: str
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """In a separable plane, the forces of eq. 5 whatever the twist (see Vertical); elsewhere they depend on it."""
        raise ValueError(f"{self!r}: the forces depend on the twist")

    def __repr__(self) -> str:
        return f"<plane {self.name}>"


class Vertical(Plane):
    """Gravity along world -y at the object's origin: the load is (R(theta)^T (0, weight), 0), whatever the twist."""

    name, separable, gravity_in_plane = "vertical", True, True

    def load_wrench(self, physics: Constants, theta: float, v: ArrayLike | None = None) -> np.ndarray:
        return np.array([physics.weight * math.sin(theta), physics.weight * math.cos(theta), 0.0])

    def closest_feasible_velocity(self, physics: Constants, theta: float, forces: Forces, velocity: VelocityRows,
                                  v_desired: np.ndarray, n_fingers: int, solver: str) -> Solution:
        """The least forces against the load (balance), and v the projection of v_d on the mode's velocity
        polyhedron."""
        balanced = self.balance(physics, theta, forces, n_fingers, solver)
        if balanced is None:
            return INFEASIBLE
        v = project_velocity(v_desired, velocity, solver)
        if v is None:
            return INFEASIBLE
        return Solution(True, v, *balanced)

    def balance(self, physics: Constants, theta: float, forces: Forces, n_fingers: int, solver: str
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """(finger_forces, env_forces) of the least forces against the load at angle theta, whatever the twist, or
        None if the columns cannot supply it."""
        alpha = least_forces(forces, self.load_wrench(physics, theta).tolist(), solver)
        return None if alpha is None else split(forces, alpha.tolist(), n_fingers)


def _limit_surface_norm(physics: Constants, v) -> float:
    """|v|_A^-1 = sqrt(v^T A^-1 v) with A^-1 = diag(f_max^2, f_max^2, m_max^2)."""
    return math.sqrt(physics.ls_force ** 2 * (v[0] ** 2 + v[1] ** 2) + physics.ls_moment ** 2 * v[2] ** 2)


def limit_surface_gradient(physics: Constants, v: ArrayLike) -> np.ndarray:
    """g = A^-1 v / |v|_A^-1, the gradient of |.|_A^-1 at v (zero at v = 0); g.u <= |u|_A^-1 for every u."""
    norm = _limit_surface_norm(physics, v)
    if norm == 0.0:
        return np.zeros(3)
    return np.array([physics.ls_force ** 2 * v[0], physics.ls_force ** 2 * v[1], physics.ls_moment ** 2 * v[2]]) / norm


class Tabletop(Plane):
    """A horizontal table with an ellipsoidal limit surface (mechanics): the load at twist v is A^-1 v / |v|_A^-1,
    zero at rest or on a frictionless table; the table holds a resting object by itself."""

    name, separable, gravity_in_plane = "tabletop", False, False

    def load_wrench(self, physics: Constants, theta: float, v: ArrayLike | None = None) -> np.ndarray:
        return np.zeros(3) if v is None else limit_surface_gradient(physics, np.asarray(v, dtype=float))

    def closest_feasible_velocity(self, physics: Constants, theta: float, forces: Forces, velocity: VelocityRows,
                                  v_desired: np.ndarray, n_fingers: int, solver: str) -> Solution:
        """Solve without the finger limits; if the exact forces break one, solve again with the limits linearised
        at that twist (mechanics), whose answer is exactly feasible."""
        x = solve(_tabletop_qp(physics, forces, v_desired, velocity, None), solver)
        if x is None:
            return INFEASIBLE
        values = x.tolist()
        forces_found = _table_forces(physics, values[3:], values[:3], v_desired)
        if physics.ls_force > 0.0 and _breaks_a_limit(forces, forces_found):
            gradient = limit_surface_gradient(physics, x[:3]).tolist()
            x = solve(_tabletop_qp(physics, forces, v_desired, velocity, gradient), solver)
            if x is None:
                return INFEASIBLE
            values = x.tolist()
            forces_found = _table_forces(physics, values[3:], values[:3], v_desired)
        return Solution(True, x[:3], *split(forces, forces_found, n_fingers))


def _tabletop_qp(physics: Constants, forces: Forces, v_desired: np.ndarray, velocity: VelocityRows,
                 gradient: list[float] | None) -> QP:
    """The coupled QP in x = (v, beta), beta the force columns per unit of |v|_A^-1 in units of f_max^2:
    sum of beta wrenches = diag(1, 1, (m_max / f_max)^2) v, and the finger limits f_max^2 beta_n <= fn_max g.v with
    g = gradient (None: without the limits). On a frictionless table beta are the forces, their wrenches sum to zero
    and the limits are beta_n <= fn_max."""
    n_a, rows, no_beta = len(velocity.b), velocity.rows, [0.0] * len(forces.weight)
    support = (0.0, 0.0, 0.0) if physics.ls_force == 0.0 else (1.0, 1.0, (physics.ls_moment / physics.ls_force) ** 2)
    s_x, s_y, s_m = support
    C = []
    for i in range(0, 3 * n_a, 3):  # A v = b
        C += rows[i:i + 3] + no_beta
    # sum of beta wrenches - diag(support) v = 0, with the negative zeros of -diag(support) as before: ProxQP's
    # answers depend on such signs
    C += [-s_x, -0.0, -0.0] + forces.row(0) + [-0.0, -s_y, -0.0] + forces.row(1) + [-0.0, -0.0, -s_m] + forces.row(2)
    for i in range(3 * n_a, len(rows), 3):  # G v <= h
        C += rows[i:i + 3] + no_beta
    h = list(velocity.h)
    f2 = physics.ls_force ** 2
    for i, bound in enumerate(forces.h, start=3):
        if physics.ls_force == 0.0:
            C += [0.0, 0.0, 0.0] + forces.row(i)
            h.append(bound)
        elif gradient is not None or bound == 0.0:  # the cones, and with a gradient the limits
            C += [0.0, 0.0, 0.0] if gradient is None else [-(bound * g) for g in gradient]
            C += [f2 * c for c in forces.row(i)]
            h.append(0.0)
    return assemble([1.0, 1.0, 1.0] + [EPS * w for w in forces.weight], [-c for c in v_desired.tolist()] + no_beta,
                     C, velocity.b + [0.0, 0.0, 0.0], h, 3)


def _table_forces(physics: Constants, beta: list[float], v: list[float], v_desired: np.ndarray) -> list[float]:
    """The force columns lambda = f_max^2 beta / |v|_A^-1 of a solution of _tabletop_qp. At rest (every |v_i| within
    QP_RESIDUAL, the solvers' accuracy) |v_d|_A^-1 stands in: the forces then balance the zero wrench of rest."""
    if physics.ls_force == 0.0:
        return beta
    at_rest = max(map(abs, v)) <= QP_RESIDUAL
    speed = (_limit_surface_norm(physics, v_desired) or 1.0) if at_rest else _limit_surface_norm(physics, v)
    f2 = physics.ls_force ** 2
    return [f2 * b / speed for b in beta]


def _breaks_a_limit(forces: Forces, alpha: list[float]) -> bool:
    """Whether a finger limit f_n <= fn_max > 0 is exceeded by more than QP_RESIDUAL relative."""
    return any([alpha[column] > bound * (1.0 + QP_RESIDUAL) for column, bound in forces.limited if bound > 0.0])


VERTICAL, TABLETOP = Vertical(), Tabletop()
PLANES: dict[str, Plane] = {plane.name: plane for plane in (VERTICAL, TABLETOP)}
"""The plane models by the names task files give them."""
