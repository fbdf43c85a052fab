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
    finger:    fixed friction cone, f_n <= finger_fn_max, no velocity constraint (it follows the object)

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

Every QP is checked: a solver that gives up, raises a solver error, or returns a point violating the constraints by
more than tolerances.QP_RESIDUAL (scaled by 1 + the largest constraint bound) yields Solution(feasible=False).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from cmg_ompl.contacts import LocalContacts, Pair
from cmg_ompl.modes import Mode
from cmg_ompl.qp import DEFAULT_SOLVER, solve
from cmg_ompl.qp.problem import QP, assemble
from cmg_ompl.tolerances import QP_RESIDUAL

if TYPE_CHECKING:
    from .problem import Problem

EPS = 1e-3
"""Weight of the force regularisation eps |lambda|^2 in eq. 5."""

_SEPARATE, _FIXED, _LEFT, _RIGHT = Mode.SEPARATE, Mode.FIXED, Mode.LEFT, Mode.RIGHT
"""The modes as module globals: the QP assembly compares modes per contact, and looking a member up on the enum
class costs about ten global loads (Python 3.11)."""

_MODES = frozenset(Mode)


@dataclass(frozen=True)
class Physics:
    """The mechanical constants of one problem."""

    plane: str
    weight: float
    mu_env: float
    mu_finger: float
    finger_fn_max: float
    ls_force: float
    ls_moment: float

    @staticmethod
    def from_problem(problem: Problem) -> "Physics":
        """Read the constants of a Problem; m_max = f_max * (mean distance of the object's area from its origin)."""
        ls_force = problem.support_mu * problem.gravity
        return Physics(
            plane=problem.plane,
            weight=float(problem.gravity),
            mu_env=float(problem.mu),
            mu_finger=float(problem.fingers.mu),
            finger_fn_max=float(problem.fingers.max_normal_force),
            ls_force=float(ls_force),
            ls_moment=float(ls_force * mean_distance(problem.obj.vertices)),
        )


@dataclass(frozen=True, eq=False)
class Solution:
    """The outcome of a mechanics QP; forces are (normal, tangential) per contact, fingers then environment."""

    feasible: bool
    v: np.ndarray | None
    finger_forces: np.ndarray | None
    env_forces: np.ndarray | None


INFEASIBLE = Solution(False, None, None, None)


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


def contact_pairs(points: ArrayLike, normals: ArrayLike) -> list[Pair]:
    """(point, normal) pairs of Python floats from (k, 2) arrays of points and normals."""
    points = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    return list(zip(points, np.asarray(normals, dtype=float).reshape(-1, 2).tolist()))



class Forces(NamedTuple):
    """Contact forces as amounts alpha >= 0 of k force columns, with friction and finger limits G alpha <= h
    (the friction rows are homogeneous, h = 0), as Python lists."""

    matrix: list[float]  # (3 + m) x k, by rows: the wrench on the object per unit of each column, then G
    weight: list[float]  # |lambda|^2 per unit^2 of each column
    h: list[float]
    owners: list[tuple[int, float, float]]  # per column: 2 * its contact (its index in _split), normal, tangential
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


def _columns(mode: Mode, mu: float) -> tuple[tuple[float, float], ...]:
    """A contact's force columns as (normal, tangential) coefficients: f_n, f_t+, f_t- when fixed, else f_n with
    its sliding friction (right slides along +t, so friction is -mu f_n along t; left +mu f_n), none if separate."""
    if mode == _FIXED:
        return (1.0, 0.0), (0.0, 1.0), (0.0, -1.0)
    if mode == _RIGHT:
        return ((1.0, -mu),)
    if mode == _LEFT:
        return ((1.0, mu),)
    return ()


def force_model(physics: Physics, fingers: Sequence[Pair], env: Sequence[Pair], modes: Sequence[Mode]) -> Forces:
    """The force columns of the fingers (fixed, limited) then of the environment contacts (in their modes)."""
    contacts = ([(p, n, physics.mu_finger, _FIXED, True) for p, n in fingers]
                + [(p, n, physics.mu_env, m, False) for (p, n), m in zip(env, modes)])
    limited = math.isfinite(physics.finger_fn_max)
    wx, wy, wm, weight, owners = [], [], [], [], []
    entries, bounds, limits = [], [], []  # G's rows as (column, coefficient) pairs, h, and the finger limits
    for i, ((px, py), (nx, ny), mu, mode, is_finger) in enumerate(contacts):
        first = len(weight)
        for cn, ct in _columns(mode, mu):
            ux, uy = cn * nx + ct * ny, cn * ny - ct * nx  # cn n + ct t with t = (n_y, -n_x)
            wx.append(ux)
            wy.append(uy)
            wm.append(px * uy - py * ux)
            weight.append(cn * cn + ct * ct)
            owners.append((2 * i, cn, ct))
        if mode == _FIXED:  # f_t+ + f_t- - mu f_n <= 0
            entries.append(((first, -mu), (first + 1, 1.0), (first + 2, 1.0)))
            bounds.append(0.0)
        if is_finger and limited:  # f_n <= finger_fn_max
            entries.append(((first, 1.0),))
            bounds.append(physics.finger_fn_max)
            limits.append((first, physics.finger_fn_max))
    k = len(weight)
    matrix = wx + wy + wm + [0.0] * (len(bounds) * k)
    for row, row_entries in enumerate(entries, start=3):
        for column, value in row_entries:
            matrix[row * k + column] = value
    return Forces(matrix, weight, bounds, owners, len(contacts), limits)


class _VelocityRows(NamedTuple):
    """The mode's velocity constraints on v: the rows of A then of G, flattened (3 numbers per row), with A v = b
    and G v <= h."""

    rows: list[float]
    b: list[float]
    h: list[float]


def _velocity_rows(env: Sequence[Pair], distances: Sequence[float], modes: Sequence[Mode]) -> _VelocityRows:
    """The mode's velocity constraints A v = b and G v <= h."""
    A, b, G, h = [], [], [], []
    for ((px, py), (nx, ny)), d, mode in zip(env, distances, modes):
        normal = [nx, ny, px * ny - py * nx]
        tangent = [ny, -nx, -px * nx - py * ny]  # t = (n_y, -n_x)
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
    return _VelocityRows(A + G, b, h)


def check_modes(env: Sequence[Pair], modes: Sequence[Mode]) -> None:
    """Raise ValueError unless there is one known mode per environment contact."""
    if len(modes) != len(env) or any(m not in _MODES for m in modes):
        raise ValueError(f"need one mode of {', '.join(Mode)} per environment contact, got {tuple(modes)}")


def gravity_wrench(physics: Physics, theta: float) -> list[float]:
    """The wrench the contacts must supply against gravity, in the object frame: (R^T (0, weight), 0)."""
    return [physics.weight * math.sin(theta), physics.weight * math.cos(theta), 0.0]


def _split(forces: Forces, alpha: list[float], n_fingers: int) -> tuple[np.ndarray, np.ndarray]:
    """(finger_forces, env_forces) as (normal, tangential) rows from the column amounts alpha."""
    per_contact = [0.0] * (2 * forces.n_contacts)
    for (j, cn, ct), amount in zip(forces.owners, alpha):
        per_contact[j] += cn * amount
        per_contact[j + 1] += ct * amount
    pairs = np.array(per_contact, dtype=float).reshape(-1, 2)
    return pairs[:n_fingers], pairs[n_fingers:]


def _force_qp(forces: Forces, target) -> QP:
    """min |lambda|^2 over amounts alpha >= 0 of the (k > 0) force columns with wrenches summing to target."""
    return assemble(forces.weight, [0.0] * len(forces.weight), forces.matrix, list(target), forces.h, 0)


def least_forces(forces: Forces, target: ArrayLike, solver: str) -> np.ndarray | None:
    """min |lambda|^2 over the force columns whose wrenches sum to target (3 numbers), or None if none do."""
    if not forces.weight:
        largest = max(abs(c) for c in target)
        return np.zeros(0) if largest <= QP_RESIDUAL * (1.0 + largest) else None
    return solve(_force_qp(forces, target), solver)


def _velocity_qp(v_desired: np.ndarray, velocity: _VelocityRows) -> QP:
    """min |v - v_d|^2 s.t. A v = b, G v <= h (at least one row)."""
    return assemble([1.0, 1.0, 1.0], [-c for c in v_desired.tolist()], velocity.rows, velocity.b, velocity.h, 3)


def _project_velocity(v_desired: np.ndarray, velocity: _VelocityRows, solver: str) -> np.ndarray | None:
    """The Euclidean projection of v_d onto {v : A v = b, G v <= h}, or None if that set is empty."""
    if not velocity.rows:
        return v_desired.copy()
    return solve(_velocity_qp(v_desired, velocity), solver)


def _limit_surface_norm(physics: Physics, v) -> float:
    """|v|_A^-1 = sqrt(v^T A^-1 v) with A^-1 = diag(f_max^2, f_max^2, m_max^2)."""
    return math.sqrt(physics.ls_force ** 2 * (v[0] ** 2 + v[1] ** 2) + physics.ls_moment ** 2 * v[2] ** 2)


def limit_surface_gradient(physics: Physics, v: ArrayLike) -> np.ndarray:
    """g = A^-1 v / |v|_A^-1, the gradient of |.|_A^-1 at v (zero at v = 0); g.u <= |u|_A^-1 for every u."""
    norm = _limit_surface_norm(physics, v)
    if norm == 0.0:
        return np.zeros(3)
    return np.array([physics.ls_force ** 2 * v[0], physics.ls_force ** 2 * v[1], physics.ls_moment ** 2 * v[2]]) / norm


def _tabletop_qp(physics: Physics, forces: Forces, v_desired: np.ndarray, velocity: _VelocityRows,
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


def _table_forces(physics: Physics, beta: list[float], v: list[float], v_desired: np.ndarray) -> list[float]:
    """The force columns lambda = f_max^2 beta / |v|_A^-1 of a solution of _tabletop_qp. At rest (every |v_i| within
    QP_RESIDUAL, the solvers' accuracy) |v_d|_A^-1 stands in: the forces then balance the zero wrench of rest."""
    if physics.ls_force == 0.0:
        return beta
    at_rest = max(map(abs, v)) <= QP_RESIDUAL
    speed = (_limit_surface_norm(physics, v_desired) or 1.0) if at_rest else _limit_surface_norm(physics, v)
    f2 = physics.ls_force ** 2
    return [f2 * b / speed for b in beta]


def _tabletop(physics: Physics, forces: Forces, v_desired: np.ndarray, velocity: _VelocityRows, n_fingers: int,
              solver: str) -> Solution:
    """Eq. 5 on the table: solve without the finger limits; if the exact forces break one, solve again with the
    limits linearised at that twist (module docstring), whose answer is exactly feasible."""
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
    return Solution(True, x[:3], *_split(forces, forces_found, n_fingers))


def _breaks_a_limit(forces: Forces, alpha: list[float]) -> bool:
    """Whether a finger limit f_n <= fn_max > 0 is exceeded by more than QP_RESIDUAL relative."""
    return any([alpha[column] > bound * (1.0 + QP_RESIDUAL) for column, bound in forces.limited if bound > 0.0])


def closest_feasible_velocity(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                              modes: Sequence[Mode], v_desired: ArrayLike, solver: str = DEFAULT_SOLVER) -> Solution:
    """Eq. 5: the twist closest to v_desired that the contact mode and quasistatic equilibrium allow, the fingers
    and env in the object frame at angle theta.

    See also closest_feasible_velocity_arrays, the same with the contacts as arrays."""
    pairs = env.pairs
    check_modes(pairs, modes)
    v_desired = np.asarray(v_desired, dtype=float)
    forces = force_model(physics, fingers, pairs, modes)
    velocity = _velocity_rows(pairs, env.gaps, modes)
    n_fingers = len(fingers)
    if physics.plane == "tabletop":
        return _tabletop(physics, forces, v_desired, velocity, n_fingers, solver)
    alpha = least_forces(forces, gravity_wrench(physics, theta), solver)
    if alpha is None:
        return INFEASIBLE
    v = _project_velocity(v_desired, velocity, solver)
    if v is None:
        return INFEASIBLE
    return Solution(True, v, *_split(forces, alpha.tolist(), n_fingers))


def closest_feasible_velocity_arrays(physics: Physics, theta: float, finger_points: ArrayLike,
                                     finger_normals: ArrayLike, env_points: ArrayLike, env_normals: ArrayLike,
                                     env_distances: ArrayLike, modes: Sequence[Mode], v_desired: ArrayLike,
                                     solver: str = DEFAULT_SOLVER) -> Solution:
    """closest_feasible_velocity with the fingers' and env's points and normals as (k, 2) arrays, their signed
    distances as an array."""
    env = LocalContacts(contact_pairs(env_points, env_normals),
                        np.asarray(env_distances, dtype=float).reshape(-1).tolist())
    return closest_feasible_velocity(physics, theta, contact_pairs(finger_points, finger_normals), env, modes,
                                     v_desired, solver)


def mode_velocity(env: LocalContacts, modes: Sequence[Mode], v_desired: ArrayLike, solver: str = DEFAULT_SOLVER
                  ) -> np.ndarray | None:
    """The projection of v_d onto the mode's velocity constraints alone (eq. 2: A v = b, G v <= h), None if they
    admit no twist. In the vertical plane it is the twist of closest_feasible_velocity whenever that is feasible,
    whatever the fingers."""
    check_modes(env.pairs, modes)
    return _project_velocity(np.asarray(v_desired, dtype=float), _velocity_rows(env.pairs, env.gaps, modes), solver)


def feasibility_depends_on_twist(physics: Physics, solver: str) -> bool:
    """Whether eq. 5 solved by `solver` can be feasible for one desired twist and not for another. In the vertical
    plane the exact answer cannot: v_d enters only the objective, and the force problem (balancing the weight) and
    the mode's velocity polyhedron do not involve v; daqp and quadprog keep to that, but ProxQP's infeasibility test
    misjudges about 1 in 100 problems, depending on v_d, and other backends are not known to be exact. On the table
    the forces must match the friction wrench of the motion, so feasibility depends on it."""
    return physics.plane == "tabletop" or solver not in ("daqp", "quadprog")


def static_equilibrium(physics: Physics, theta: float, fingers: Sequence[Pair], env: LocalContacts,
                       solver: str = DEFAULT_SOLVER) -> bool:
    """Whether the object can rest (v = 0) with env contacts sticking, fingers fixed and force limits on: some
    admissible forces balance gravity, gravity_wrench(theta).

    The gaps are ignored. In the tabletop plane this is always True: zero contact forces hold a resting object.
    See also static_equilibrium_arrays, the same with the contacts as arrays."""
    if physics.plane == "tabletop":
        return True
    forces = force_model(physics, fingers, env.pairs, (_FIXED,) * len(env))
    return least_forces(forces, gravity_wrench(physics, theta), solver) is not None


def static_equilibrium_arrays(physics: Physics, theta: float, finger_points: ArrayLike, finger_normals: ArrayLike,
                              env_points: ArrayLike, env_normals: ArrayLike, solver: str = DEFAULT_SOLVER) -> bool:
    """static_equilibrium with the fingers' and env's points and normals as (k, 2) arrays."""
    env = contact_pairs(env_points, env_normals)
    return static_equilibrium(physics, theta, contact_pairs(finger_points, finger_normals),
                              LocalContacts(env, [0.0] * len(env)), solver)
