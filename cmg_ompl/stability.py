"""The stability margin of a motion step (paper Section V-A, in the spirit of Hou and Mason).

The margin rho is the half-side of the largest cube of disturbance wrenches the contacts can take on top of their
load, with the same contacts, modes, friction cones and finger force limits (docs/design.md, "Stability margin"):
every world-axis force with |f_x|, |f_y| <= rho weight and every moment with |m| <= rho weight length. The load is
the wrench the contacts supply in the undisturbed motion, the plane model's load (planes: gravity's opposite, or the
table's friction).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from cmg_ompl.contact_qp import Forces, check_modes, force_model, least_forces
from cmg_ompl.contacts import LocalContacts, Pair
from cmg_ompl.mechanics import Physics
from cmg_ompl.modes import Mode
from cmg_ompl.qp import DEFAULT_SOLVER

_OPTIMAL, _UNBOUNDED = 0, 3
"""scipy.optimize.linprog's statuses for an optimum and for an unbounded problem (no disturbance of the cube breaks
the contacts)."""

_CUBE = np.array([[sx, sy, sm] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sm in (-1.0, 1.0)])
"""The 8 vertices of the unit cube |f_x|, |f_y|, |m| <= 1: the L-infinity ball of disturbances."""


def _disturbances(physics: Physics, theta: float, length: float) -> np.ndarray:
    """The cube's vertices as object-frame wrenches (8, 3): weight (R(theta)^T (s_x, s_y), length s_m), so the
    force components are along the WORLD axes in units of the weight and the moment is in units of weight * length."""
    c, s = math.cos(theta), math.sin(theta)
    sx, sy, sm = _CUBE.T
    return physics.weight * np.column_stack([c * sx + s * sy, c * sy - s * sx, length * sm])


def _margin_problem(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                    modes: Sequence[Mode], v, length: float) -> tuple[Forces, np.ndarray, np.ndarray]:
    """The force columns of the mode, the supplied wrench w and the 8 disturbance vertices d_k."""
    check_modes(env.pairs, modes)
    forces = force_model(physics.finger, physics.mu_env, fingers, env.pairs, tuple(modes))
    return forces, physics.plane.load_wrench(physics, theta, v), _disturbances(physics, theta, length)


def stability_margin(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                     modes: Sequence[Mode], v: ArrayLike, *, length: float) -> float | None:
    """The motion's stability margin: the largest rho >= 0 such that the contacts (object frame at angle theta, gaps
    ignored), in their modes with the same friction cones and finger limits, balance w + d for every disturbance d of
    the cube rho * _disturbances.

    A convex set holds the cube iff it holds its vertices d_k, so this is one LP over 8 copies of the force columns:
    max rho  s.t.  W alpha_k = w + rho d_k,  G alpha_k <= h,  alpha_k >= 0  (k = 1..8). Returns inf when rho is
    unbounded (the contacts resist every disturbance), None when even w alone cannot be balanced or the LP fails.
    """
    from scipy.optimize import linprog  # most of a second to import: only where margins are asked for

    forces, w, d = _margin_problem(physics, theta, fingers, env, modes, v, length)
    n, k = len(d), len(forces.weight)
    cost = np.zeros(n * k + 1)
    cost[-1] = -1.0
    A = np.hstack([np.kron(np.eye(n), forces.wrench), -d.reshape(-1, 1)])
    G = np.hstack([np.kron(np.eye(n), forces.G), np.zeros((n * len(forces.G), 1))])
    result = linprog(cost, A_ub=G if len(G) else None, b_ub=np.tile(forces.h, n) if len(G) else None,
                     A_eq=A, b_eq=np.tile(w, n), bounds=(0.0, None), method="highs",
                     options={"presolve": False})  # HiGHS's presolve may leave "unbounded or infeasible" open
    if result.status == _UNBOUNDED:
        return math.inf
    return max(0.0, float(result.x[-1])) if result.status == _OPTIMAL else None


def margin_reaches(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts, modes: Sequence[Mode],
                   v: ArrayLike, radius: float, *, length: float, solver: str = DEFAULT_SOLVER) -> bool:
    """Whether stability_margin(...) >= radius, by balancing the 8 loads w + radius d_k one least-force QP each
    (cheaper than the LP; stops at the first load the contacts cannot balance)."""
    forces, w, d = _margin_problem(physics, theta, fingers, env, modes, v, length)
    return all(least_forces(forces, w + radius * dk, solver) is not None for dk in d)
