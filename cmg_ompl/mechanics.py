"""Quasistatic contact mechanics of a planar rigid object (paper Section IV, eq. 5 and 6).

Conventions (docs/design.md): contact points p and unit normals n are in the OBJECT frame, n points into the
object, the tangent is t = (n_y, -n_x). The body twist is v = (vx, vy, omega). Contact i receives the force
f = f_n n + (f_t+ - f_t-) t and so applies the wrench (f_x, f_y, p_x f_y - p_y f_x) to the object, about its origin.
Its normal velocity is a.v with a = (n_x, n_y, p_x n_y - p_y n_x), its tangential velocity b.v with
b = (t_x, t_y, p_x t_y - p_y t_x).

Mode constraints (docs/original_code.md §2.3), d the signed distance of an environment contact:

    separate:  no force,                          a.v >= -d
    fixed:     f_t+ + f_t- <= mu f_n,             a.v = -d,  b.v = 0
    right:     f_t- = mu f_n, f_t+ = 0,           a.v = -d,  b.v >= 0   (slides along +t, friction along -t)
    left:      f_t+ = mu f_n, f_t- = 0,           a.v = -d,  b.v <= 0
    finger:    the finger model (contact_models.PointFinger): a fixed friction cone, f_n <= fn_max, no velocity
               constraint (it follows the object)

all forces >= 0. The finger normal-force limit applies in BOTH planes (the original applied it only in the vertical
plane, docs/original_code.md §1.0). The forces are solved for as nonnegative amounts of force "columns": fixed contacts
have the columns f_n, f_t+, f_t-; a sliding contact has one column, f_n with its friction mu f_n attached; a separating
contact has none. This is the variable vector of eq. 5 with the mode's equalities eliminated.

Equilibrium (eq. 6):
  vertical: sum of contact wrenches = (R(theta)^T (0, weight), 0), cancelling gravity at the origin.
  tabletop: the table's friction follows an ellipsoidal limit surface with A = diag(1/f_max^2, 1/f_max^2, 1/m_max^2),
    f_max = support_mu weight, m_max = f_max r, r the mean distance of the object's area from its origin (uniform
    pressure). At twist v != 0 the table applies -A^-1 v / |v|_A^-1 with |v|_A^-1 = sqrt(v^T A^-1 v), so the contacts
    supply +A^-1 v / |v|_A^-1: the forces depend on the direction of v only. Writing the forces as
    lambda = f_max^2 beta / |v|_A^-1 makes this linear, sum of beta wrenches = diag(1, 1, (m_max / f_max)^2) v, and
    every force constraint homogeneous, except the finger limit, which becomes f_max^2 beta_n <= fn_max |v|_A^-1:
    not convex. So the QP is solved without the limits first; if the exact forces of that answer v_0 break a limit,
    it is solved again with f_max^2 beta_n <= fn_max g.v, g = A^-1 v_0 / |v_0|_A^-1. Since g.v <= |v|_A^-1, that
    answer is exactly feasible; the bound is tight along v_0 and conservative elsewhere (one convex-concave step:
    it may stop an object that some other direction, e.g. a turn, could still move).
    At rest (v = 0) the table can hold any wrench inside its limit surface; the model asks the contacts for the zero
    wrench, so a free object, or one pushed more weakly than f_max, is feasible at rest.

Cost (eq. 5): |v - v_d|^2 + EPS |lambda|^2. In the vertical plane the velocity rows involve only v and the force rows
and equilibrium only lambda, so the QP separates: v is the Euclidean projection of v_d onto the mode's velocity
polyhedron, and the forces are the least-norm solution of the force constraints (EPS then does not matter). In the
tabletop plane the parts are coupled and the force term is EPS |beta|^2 (beta, unlike lambda, scales with the speed, and
a push through the centre has |beta| = |v|): that push yields v = v_d / (1 + EPS), as the original did
(docs/original_code.md §3.3: -0.19980 for -0.2). The original weighted f_n, f_t+ by 0.001 and f_t- by 0.005
(docs/original_code.md §2.3); we use a symmetric EPS = 1e-3, which reproduces every reference value.

The pieces live in three modules: contact_models (what a finger or an environment contact can push with),
contact_qp (a mode's force columns and velocity rows, the least forces, the twist projection) and planes (the load
and how each plane solves eq. 5); this module holds the constants (Physics) and the entry points.

Every QP is checked: a solver that gives up, raises a solver error, or returns a point violating the constraints by
more than tolerances.QP_RESIDUAL (scaled by 1 + the largest constraint bound) yields Solution(feasible=False).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .contact_models import FingerModel, PointFinger
from .contact_qp import Solution, check_modes, force_model, project_velocity, velocity_rows
from .contacts import LocalContacts, Pair
from .modes import Mode
from .planes import PLANES, Plane
from .qp import DEFAULT_SOLVER

if TYPE_CHECKING:
    from .problem import Problem


@dataclass(frozen=True)
class Physics:
    """The mechanical constants of one problem: its plane model, the weight, the environment's friction, the finger
    model, and the table's limit surface f_max, m_max (zero in the vertical plane)."""

    plane: Plane
    weight: float
    mu_env: float
    finger: FingerModel
    ls_force: float
    ls_moment: float

    @staticmethod
    def from_problem(problem: Problem) -> "Physics":
        """Read the constants of a Problem; m_max = f_max * (mean distance of the object's area from its origin)."""
        ls_force = problem.support_mu * problem.gravity
        return Physics(
            plane=PLANES[problem.plane],
            weight=float(problem.gravity),
            mu_env=float(problem.mu),
            finger=PointFinger(float(problem.fingers.mu), float(problem.fingers.max_normal_force)),
            ls_force=float(ls_force),
            ls_moment=float(ls_force * mean_distance(problem.obj.vertices)),
        )


def mean_distance(vertices: ArrayLike) -> float:
    """Mean distance |p| over the polygon's area, exactly: a fan of triangles (0, a, b) from the origin.

    Over the triangle (0, a, b), p = s (a + u (b - a)) with dA = s (a x b) ds du, so its integral of |p| is
    (a x b) / 3 * mean of |a + u (b - a)| over u in [0, 1], a line integral with the closed form
    F(x) = (x sqrt(h^2 + x^2) + h^2 asinh(x / h)) / 2, h the line's distance from the origin, x the position along it.
    Signed areas make this exact for any simple polygon, convex or not, origin inside or not.
    """
    a = np.asarray(vertices, dtype=float)
    b = np.roll(a, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    edge = b - a
    length = np.hypot(edge[:, 0], edge[:, 1])
    used = np.abs(cross) > 0.0
    h = np.abs(cross[used]) / length[used]
    direction = edge[used] / length[used, None]
    x0 = np.einsum("ij,ij->i", a[used], direction)
    x1 = np.einsum("ij,ij->i", b[used], direction)

    def primitive(x: ArrayLike):
        return 0.5 * (x * np.hypot(h, x) + h * h * np.arcsinh(x / h))

    line_mean = (primitive(x1) - primitive(x0)) / length[used]
    return float(np.sum(cross[used] * line_mean / 3.0) / (0.5 * np.sum(cross)))


def closest_feasible_velocity(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                              modes: Sequence[Mode], v_desired: ArrayLike, solver: str = DEFAULT_SOLVER) -> Solution:
    """Eq. 5: the twist closest to v_desired that the contact mode and quasistatic equilibrium allow, the fingers
    and env in the object frame at angle theta (the plane model solves it)."""
    pairs = env.pairs
    check_modes(pairs, modes)
    forces = force_model(physics.finger, physics.mu_env, fingers, pairs, modes)
    return physics.plane.closest_feasible_velocity(physics, theta, forces, velocity_rows(pairs, env.gaps, modes),
                                                   np.asarray(v_desired, dtype=float), len(fingers), solver)


def balancing_forces(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                     modes: Sequence[Mode], solver: str = DEFAULT_SOLVER) -> tuple[np.ndarray, np.ndarray] | None:
    """In a separable plane (the vertical), the forces of closest_feasible_velocity whatever the twist: the least
    finger and environment forces (finger_forces, env_forces) under the mode against the load, None if there are none
    (eq. 5 is then infeasible for every v_d)."""
    pairs = env.pairs
    check_modes(pairs, modes)
    forces = force_model(physics.finger, physics.mu_env, fingers, pairs, modes)
    return physics.plane.balance(physics, theta, forces, len(fingers), solver)


def mode_velocity(env: LocalContacts, modes: Sequence[Mode], v_desired: ArrayLike, solver: str = DEFAULT_SOLVER
                  ) -> np.ndarray | None:
    """The projection of v_d onto the mode's velocity constraints alone (eq. 2: A v = b, G v <= h), None if they
    admit no twist. In a separable plane (the vertical) it is the twist of closest_feasible_velocity whenever that
    is feasible, whatever the fingers."""
    check_modes(env.pairs, modes)
    return project_velocity(np.asarray(v_desired, dtype=float), velocity_rows(env.pairs, env.gaps, modes), solver)


def feasibility_depends_on_twist(physics: Physics, solver: str) -> bool:
    """Whether eq. 5 solved by `solver` can be feasible for one desired twist and not for another. In a separable
    plane (the vertical) the exact answer cannot: v_d enters only the objective, and the force problem (balancing
    the weight) and the mode's velocity polyhedron do not involve v; daqp and quadprog keep to that, but ProxQP's
    infeasibility test misjudges about 1 in 100 problems, depending on v_d, and other backends are not known to be
    exact. On the table the forces must match the friction wrench of the motion, so feasibility depends on it."""
    return not physics.plane.separable or solver not in ("daqp", "quadprog")
