"""Quasistatic contact mechanics of a planar rigid object (paper Section IV, eq. 5 and 6).

Conventions (docs/interfaces.md): contact points p and unit normals n are in the OBJECT frame, n points into the
object, the tangent is t = (n_y, -n_x). The body twist is v = (vx, vy, omega). Contact i receives the force
f = f_n n + (f_t+ - f_t-) t and so applies the wrench (f_x, f_y, p_x f_y - p_y f_x) to the object, about its origin.
Its normal velocity is a.v with a = (n_x, n_y, p_x n_y - p_y n_x), its tangential velocity b.v with
b = (t_x, t_y, p_x t_y - p_y t_x).

Mode constraints (facts §2.3), d the signed distance of an environment contact:

    separate:  no force,                          a.v >= -d
    fixed:     f_t+ + f_t- <= mu f_n,             a.v = -d,  b.v = 0
    right:     f_t- = mu f_n, f_t+ = 0,           a.v = -d,  b.v >= 0   (slides along +t, friction along -t)
    left:      f_t+ = mu f_n, f_t- = 0,           a.v = -d,  b.v <= 0
    finger:    fixed friction cone, f_n <= finger_fn_max, no velocity constraint (it follows the object)

all forces >= 0. The finger normal-force limit applies in BOTH planes (the original applied it only in the vertical
plane, facts §1.0). The forces are solved for as nonnegative amounts of force "columns": fixed contacts have the
columns f_n, f_t+, f_t-; a sliding contact has one column, f_n with its friction mu f_n attached; a separating contact
has none. This is the variable vector of eq. 5 with the mode's equalities eliminated.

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
tabletop plane the parts are coupled and the force term is EPS |beta|^2 (beta, unlike lambda, scales with the speed,
and a push through the centre has |beta| = |v|): that push yields v = v_d / (1 + EPS), as the original did
(facts §3.3: -0.19980 for -0.2). The original weighted f_n, f_t+ by 0.001 and f_t- by 0.005 (facts §2.3); we use a
symmetric EPS = 1e-3, which reproduces every reference value.

Every QP is checked: a solver that gives up, raises a solver error, or returns a point violating the constraints by
more than tolerances.QP_RESIDUAL (scaled by 1 + the largest constraint bound) yields Solution(feasible=False).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import daqp
import numpy as np
import proxsuite
import qpsolvers
import quadprog
from scipy.optimize import linprog

from cmg_ompl.tolerances import QP_RESIDUAL

log = logging.getLogger(__name__)

DEFAULT_SOLVER = "daqp"
"""The default QP backend: daqp was the fastest here and agreed with quadprog on 2000 random cases, where proxqp
(ProxSuite) was 3x slower and called about 1% of feasible problems infeasible (benchmarks/bench_qp.py)."""

EPS = 1e-3
"""Weight of the force regularisation eps |lambda|^2 in eq. 5."""

MODES = ("separate", "fixed", "left", "right")

PROXQP_EPS_ABS = 1e-8
"""ProxQP's absolute stopping tolerance; its default (1e-3 through qpsolvers) is far looser than QP_RESIDUAL."""

QUADPROG_SLACK = 1e-10
"""quadprog has no feasibility tolerance: at a degenerate optimum (e.g. at rest, every cone at its apex) it adds a
constraint violated only by rounding, finds it dependent on the active set and reports "inconsistent". Relaxing each
inequality by this much (relative to 1 + |bound|), far below QP_RESIDUAL, prevents those false infeasibilities."""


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
    def from_problem(problem) -> "Physics":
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


def mean_distance(vertices) -> float:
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

    def primitive(x):
        return 0.5 * (x * np.hypot(h, x) + h * h * np.arcsinh(x / h))

    line_mean = (primitive(x1) - primitive(x0)) / length[used]
    return float(np.sum(cross[used] * line_mean / 3.0) / (0.5 * np.sum(cross)))


def _contacts(points, normals) -> list[tuple[list[float], list[float]]]:
    """(point, normal) pairs of Python floats, which are faster than numpy for a handful of contacts."""
    points = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    return list(zip(points, np.asarray(normals, dtype=float).reshape(-1, 2).tolist()))


@dataclass(frozen=True, eq=False)
class _QP:
    """min 1/2 x^T P x + q^T x  s.t.  C[:n_eq] x = upper[:n_eq],  C[n_eq:] x <= upper[n_eq:],  x >= lower."""

    P: np.ndarray
    q: np.ndarray
    C: np.ndarray
    upper: np.ndarray
    n_eq: int
    lower: np.ndarray  # -inf for a free variable

    def violation(self, x: np.ndarray) -> float:
        """The largest constraint violation of x, relative to 1 + the largest bound."""
        r = self.C @ x - self.upper
        worst = max(r.max(initial=0.0), -r[: self.n_eq].min(initial=0.0), (self.lower - x).max())
        return float(worst) / (1.0 + float(np.abs(self.upper).max(initial=0.0)))


def _assemble(P, q, A, b, G, h, lower) -> _QP:
    """The _QP with  A x = b,  G x <= h  and  x >= lower."""
    return _QP(P, q, np.concatenate([A, G]), np.concatenate([b, h]), len(A), lower)


def _daqp(qp: _QP) -> np.ndarray | None:
    """DAQP (dual active set): bounds on every variable, then the rows; exit flags > 0 mean solved."""
    n, m = len(qp.q), len(qp.C)
    sense = np.zeros(n + m, dtype=np.intc)
    sense[n:n + qp.n_eq] = 5  # DAQP's "equality" flag
    upper = np.concatenate([np.full(n, np.inf), qp.upper])
    lower = np.concatenate([qp.lower, np.full(m, -np.inf)])
    x, _, exitflag, _ = daqp.solve(qp.P, qp.q, qp.C, upper, lower, sense)
    return x if exitflag > 0 else None


def _proxqp(qp: _QP) -> np.ndarray | None:
    """ProxQP dense (augmented Lagrangian), solved to PROXQP_EPS_ABS. The bounds go in as box constraints: as rows
    of C, ProxQP calls more feasible problems primal infeasible. Its infeasibility test (eps_primal_inf 1e-4) still
    misjudges about 1 in 100 random contact problems; tightening it makes infeasible problems run 10^4 iterations."""
    e, n = qp.n_eq, len(qp.q)
    result = proxsuite.proxqp.dense.solve(
        qp.P, qp.q, qp.C[:e], qp.upper[:e], qp.C[e:], np.full(len(qp.C) - e, -np.inf), qp.upper[e:],
        l_box=qp.lower, u_box=np.full(n, np.inf), eps_abs=PROXQP_EPS_ABS, eps_rel=0.0,
    )
    return result.x if result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED else None


def _quadprog(qp: _QP) -> np.ndarray | None:
    """quadprog (Goldfarb-Idnani), inequalities relaxed by QUADPROG_SLACK; it raises ValueError when inconsistent."""
    bounded = np.isfinite(qp.lower)
    rows = np.concatenate([qp.C, -np.eye(len(qp.q))[bounded]])
    upper = np.concatenate([qp.upper, -qp.lower[bounded]])
    upper[qp.n_eq:] += QUADPROG_SLACK * (1.0 + np.abs(upper[qp.n_eq:]))
    try:
        return quadprog.solve_qp(qp.P, -qp.q, -rows.T, -upper, qp.n_eq)[0]
    except ValueError as error:
        if "constraints are inconsistent" in str(error):
            return None
        raise


def _qpsolvers(qp: _QP, solver: str) -> np.ndarray | None:
    """Any other solver through qpsolvers.solve_qp with its default settings; None or a SolverError means no answer.
    A solver whose default accuracy is looser than QP_RESIDUAL (e.g. proxqp there, eps_abs 1e-3) fails the check."""
    e = qp.n_eq
    try:
        return qpsolvers.solve_qp(qp.P, qp.q, qp.C[e:], qp.upper[e:], qp.C[:e], qp.upper[:e], lb=qp.lower,
                                  solver=solver)
    except qpsolvers.SolverError:
        return None


_BACKENDS = {"proxqp": _proxqp, "daqp": _daqp, "quadprog": _quadprog}
"""Solvers called directly (qpsolvers' conversions cost more than these small QPs); others go through qpsolvers."""


def _solve(qp: _QP, solver: str) -> np.ndarray | None:
    """The minimiser of qp, or None if the solver fails or its answer violates a constraint by > QP_RESIDUAL.

    A backend that raises is a failed solve too: the error is logged (once per solver and error type) and the
    problem counts as infeasible, so a faulty solver makes the planner report failure instead of crashing."""
    backend = _BACKENDS.get(solver)
    try:
        x = backend(qp) if backend is not None else _qpsolvers(qp, solver)
    except Exception as error:  # any fault of a third-party solver is an infeasible answer, logged
        _log_solver_error(solver, error)
        return None
    if x is None or not qp.violation(x) <= QP_RESIDUAL:  # "not <=" also rejects NaN
        return None
    return x


_LOGGED_ERRORS: set[tuple[str, type]] = set()


def _log_solver_error(solver: str, error: Exception) -> None:
    """Warn about a solver's exception the first time that solver raises that type of error."""
    if (solver, type(error)) not in _LOGGED_ERRORS:
        _LOGGED_ERRORS.add((solver, type(error)))
        log.warning("QP backend %r raised %s: %s; treating its problems as infeasible", solver,
                    type(error).__name__, error)


@dataclass(frozen=True, eq=False)
class _Forces:
    """Contact forces as amounts alpha >= 0 of force columns, with friction and finger limits G alpha <= h
    (the friction rows are homogeneous, h = 0)."""

    wrench: np.ndarray      # (3, k): the wrench on the object per unit of each column
    weight: np.ndarray      # (k,): |lambda|^2 per unit^2 of each column
    G: np.ndarray           # (m, k)
    h: np.ndarray           # (m,)
    n_contacts: int
    owners: list[tuple[int, int, float]]  # (row, column, value) of the map alpha -> stacked (normal, tangential)


def _columns(mode: str, mu: float) -> tuple[tuple[float, float], ...]:
    """A contact's force columns as (normal, tangential) coefficients: f_n, f_t+, f_t- when fixed, else f_n with
    its sliding friction (right slides along +t, so friction is -mu f_n along t; left +mu f_n), none if separate."""
    if mode == "fixed":
        return (1.0, 0.0), (0.0, 1.0), (0.0, -1.0)
    if mode == "right":
        return ((1.0, -mu),)
    if mode == "left":
        return ((1.0, mu),)
    return ()


def _dense(n_rows: int, n_columns: int, entries: list[tuple[int, int, float]]) -> np.ndarray:
    """The (n_rows, n_columns) matrix with the given (row, column, value) entries and zeros elsewhere."""
    matrix = np.zeros((n_rows, n_columns))
    matrix.reshape(-1)[[r * n_columns + c for r, c, _ in entries]] = [value for _, _, value in entries]
    return matrix


def _force_model(physics: Physics, fingers, env, modes) -> _Forces:
    """The force columns of the fingers (fixed, limited) then of the environment contacts (in their modes)."""
    contacts = ([(p, n, physics.mu_finger, "fixed", True) for p, n in fingers]
                + [(p, n, physics.mu_env, m, False) for (p, n), m in zip(env, modes)])
    limited = math.isfinite(physics.finger_fn_max)
    wrench, weight, bounds = [], [], []
    rows, owners = [], []  # (row, column, value) entries of G and of the alpha -> contact force map
    for i, ((px, py), (nx, ny), mu, mode, is_finger) in enumerate(contacts):
        first = len(weight)
        for column, (cn, ct) in enumerate(_columns(mode, mu), start=first):
            ux, uy = cn * nx + ct * ny, cn * ny - ct * nx  # cn n + ct t with t = (n_y, -n_x)
            wrench += [ux, uy, px * uy - py * ux]
            weight.append(cn * cn + ct * ct)
            owners += [(2 * i, column, cn), (2 * i + 1, column, ct)]
        if mode == "fixed":  # f_t+ + f_t- - mu f_n <= 0
            row = len(bounds)
            rows += [(row, first, -mu), (row, first + 1, 1.0), (row, first + 2, 1.0)]
            bounds.append(0.0)
        if is_finger and limited:  # f_n <= finger_fn_max
            rows.append((len(bounds), first, 1.0))
            bounds.append(physics.finger_fn_max)
    k = len(weight)
    return _Forces(wrench=np.array(wrench).reshape(k, 3).T, weight=np.array(weight),
                   G=_dense(len(bounds), k, rows), h=np.array(bounds), n_contacts=len(contacts), owners=owners)


def _velocity_rows(env, distances, modes):
    """The mode's velocity constraints on v as (A, b, G, h): A v = b and G v <= h."""
    A, b, G, h = [], [], [], []
    for ((px, py), (nx, ny)), d, mode in zip(env, distances, modes):
        normal = [nx, ny, px * ny - py * nx]
        tangent = [ny, -nx, -px * nx - py * ny]  # t = (n_y, -n_x)
        if mode == "separate":
            G += [-c for c in normal]  # a.v >= -d
            h.append(d)
            continue
        A += normal  # a.v = -d
        b.append(-d)
        if mode == "fixed":
            A += tangent  # b.v = 0
            b.append(0.0)
        elif mode == "right":
            G += [-c for c in tangent]  # b.v >= 0
            h.append(0.0)
        else:
            G += tangent  # left: b.v <= 0
            h.append(0.0)
    return np.array(A).reshape(-1, 3), np.array(b), np.array(G).reshape(-1, 3), np.array(h)


def _check_modes(env, modes) -> None:
    """Raise ValueError unless there is one known mode per environment contact."""
    if len(modes) != len(env) or any(m not in MODES for m in modes):
        raise ValueError(f"need one mode of {MODES} per environment contact, got {tuple(modes)}")


def _gravity_wrench(physics: Physics, theta: float) -> np.ndarray:
    """The wrench the contacts must supply against gravity, in the object frame: (R^T (0, weight), 0)."""
    return physics.weight * np.array([math.sin(theta), math.cos(theta), 0.0])


def _split(forces: _Forces, alpha: np.ndarray, n_fingers: int) -> tuple[np.ndarray, np.ndarray]:
    """(finger_forces, env_forces) as (normal, tangential) rows from the column amounts alpha."""
    to_contact = _dense(2 * forces.n_contacts, len(alpha), forces.owners)
    per_contact = (to_contact @ alpha).reshape(-1, 2)
    return per_contact[:n_fingers], per_contact[n_fingers:]


def _least_forces(forces: _Forces, target: np.ndarray, solver: str) -> np.ndarray | None:
    """min |lambda|^2 over the force columns whose wrenches sum to target, or None if none do."""
    if len(forces.weight) == 0:
        balanced = np.max(np.abs(target)) <= QP_RESIDUAL * (1.0 + np.max(np.abs(target)))
        return np.zeros(0) if balanced else None
    k = len(forces.weight)
    qp = _assemble(np.diag(forces.weight), np.zeros(k), forces.wrench, target, forces.G, forces.h, np.zeros(k))
    return _solve(qp, solver)


def _project_velocity(v_desired: np.ndarray, A, b, G, h, solver: str) -> np.ndarray | None:
    """The Euclidean projection of v_d onto {v : A v = b, G v <= h}, or None if that set is empty."""
    if len(A) == 0 and len(G) == 0:
        return v_desired.copy()
    return _solve(_assemble(np.eye(3), -v_desired, A, b, G, h, np.full(3, -np.inf)), solver)


def _limit_surface_norm(physics: Physics, v: np.ndarray) -> float:
    """|v|_A^-1 = sqrt(v^T A^-1 v) with A^-1 = diag(f_max^2, f_max^2, m_max^2)."""
    return math.sqrt(physics.ls_force ** 2 * (v[0] ** 2 + v[1] ** 2) + physics.ls_moment ** 2 * v[2] ** 2)


def _limit_surface_gradient(physics: Physics, v: np.ndarray) -> np.ndarray:
    """g = A^-1 v / |v|_A^-1, the gradient of |.|_A^-1 at v (zero at v = 0); g.u <= |u|_A^-1 for every u."""
    norm = _limit_surface_norm(physics, v)
    if norm == 0.0:
        return np.zeros(3)
    return np.array([physics.ls_force ** 2 * v[0], physics.ls_force ** 2 * v[1], physics.ls_moment ** 2 * v[2]]) / norm


def _tabletop_qp(physics: Physics, forces: _Forces, v_desired: np.ndarray, velocity_rows,
                 gradient: np.ndarray | None) -> _QP:
    """The coupled QP in x = (v, beta), beta the force columns per unit of |v|_A^-1 in units of f_max^2:
    sum of beta wrenches = diag(1, 1, (m_max / f_max)^2) v, and the finger limits f_max^2 beta_n <= fn_max g.v with
    g = gradient (None: without the limits). On a frictionless table beta are the forces, their wrenches sum to zero
    and the limits are beta_n <= fn_max."""
    A_v, b_v, G_v, h_v = velocity_rows
    k, n_a, n_g = len(forces.weight), len(A_v), len(G_v)
    if physics.ls_force == 0.0:
        support, G_beta, h_forces, G_v_forces = np.zeros(3), forces.G, forces.h, np.zeros((len(forces.G), 3))
    else:
        support = np.array([1.0, 1.0, (physics.ls_moment / physics.ls_force) ** 2])
        rows = forces.h == 0.0 if gradient is None else np.ones(len(forces.h), dtype=bool)  # cones, and limits
        G_beta = physics.ls_force ** 2 * forces.G[rows]
        h_forces = np.zeros(len(G_beta))
        G_v_forces = np.zeros((len(G_beta), 3)) if gradient is None else -np.outer(forces.h, gradient)
    A = np.zeros((n_a + 3, 3 + k))
    A[:n_a, :3] = A_v
    A[n_a:, :3] = -np.diag(support)
    A[n_a:, 3:] = forces.wrench
    G = np.zeros((n_g + len(G_beta), 3 + k))
    G[:n_g, :3] = G_v
    G[n_g:, :3] = G_v_forces
    G[n_g:, 3:] = G_beta
    P = np.diag(np.concatenate([np.ones(3), EPS * forces.weight]))
    return _assemble(P, np.concatenate([-v_desired, np.zeros(k)]), A, np.concatenate([b_v, np.zeros(3)]),
                     G, np.concatenate([h_v, h_forces]), np.concatenate([np.full(3, -np.inf), np.zeros(k)]))


def _table_forces(physics: Physics, beta: np.ndarray, v: np.ndarray, v_desired: np.ndarray) -> np.ndarray:
    """The force columns lambda = f_max^2 beta / |v|_A^-1 of a solution of _tabletop_qp. At rest (every |v_i| within
    QP_RESIDUAL, the solvers' accuracy) |v_d|_A^-1 stands in: the forces then balance the zero wrench of rest."""
    if physics.ls_force == 0.0:
        return beta
    at_rest = np.max(np.abs(v)) <= QP_RESIDUAL
    speed = (_limit_surface_norm(physics, v_desired) or 1.0) if at_rest else _limit_surface_norm(physics, v)
    return physics.ls_force ** 2 * beta / speed


def _tabletop(physics: Physics, forces: _Forces, v_desired: np.ndarray, velocity_rows, n_fingers: int,
              solver: str) -> Solution:
    """Eq. 5 on the table: solve without the finger limits; if the exact forces break one, solve again with the
    limits linearised at that twist (module docstring), whose answer is exactly feasible."""
    x = _solve(_tabletop_qp(physics, forces, v_desired, velocity_rows, None), solver)
    if x is None:
        return INFEASIBLE
    forces_found = _table_forces(physics, x[3:], x[:3], v_desired)
    limits = forces.h > 0.0
    if physics.ls_force > 0.0 and np.any(forces.G[limits] @ forces_found > forces.h[limits] * (1.0 + QP_RESIDUAL)):
        x = _solve(_tabletop_qp(physics, forces, v_desired, velocity_rows, _limit_surface_gradient(physics, x[:3])),
                   solver)
        if x is None:
            return INFEASIBLE
        forces_found = _table_forces(physics, x[3:], x[:3], v_desired)
    return Solution(True, x[:3], *_split(forces, forces_found, n_fingers))


def closest_feasible_velocity(physics: Physics, theta: float, finger_points, finger_normals, env_points,
                              env_normals, env_distances, modes, v_desired, solver: str = DEFAULT_SOLVER) -> Solution:
    """Eq. 5: the twist closest to v_desired that the contact mode and quasistatic equilibrium allow."""
    fingers, env = _contacts(finger_points, finger_normals), _contacts(env_points, env_normals)
    _check_modes(env, modes)
    v_desired = np.asarray(v_desired, dtype=float)
    forces = _force_model(physics, fingers, env, modes)
    velocity_rows = _velocity_rows(env, np.asarray(env_distances, dtype=float).reshape(-1).tolist(), modes)
    n_fingers = len(fingers)
    if physics.plane == "tabletop":
        return _tabletop(physics, forces, v_desired, velocity_rows, n_fingers, solver)
    alpha = _least_forces(forces, _gravity_wrench(physics, theta), solver)
    if alpha is None:
        return INFEASIBLE
    v = _project_velocity(v_desired, *velocity_rows, solver)
    if v is None:
        return INFEASIBLE
    return Solution(True, v, *_split(forces, alpha, n_fingers))


def static_equilibrium(physics: Physics, theta: float, finger_points, finger_normals, env_points, env_normals,
                       solver: str = DEFAULT_SOLVER) -> bool:
    """Whether the object can rest (v = 0) with env contacts sticking, fingers fixed and force limits on.

    Depths are ignored. In the tabletop plane this is always True: zero contact forces hold a resting object.
    """
    if physics.plane == "tabletop":
        return True
    env = _contacts(env_points, env_normals)
    forces = _force_model(physics, _contacts(finger_points, finger_normals), env, ("fixed",) * len(env))
    return _least_forces(forces, _gravity_wrench(physics, theta), solver) is not None


_CUBE = np.array([[sx, sy, sm] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sm in (-1.0, 1.0)])
"""The 8 vertices of the unit cube |f_x|, |f_y|, |m| <= 1: the L-infinity ball of disturbances."""


def _disturbances(physics: Physics, theta: float, length: float) -> np.ndarray:
    """The cube's vertices as object-frame wrenches (8, 3): weight (R(theta)^T (s_x, s_y), length s_m), so the
    force components are along the WORLD axes in units of the weight and the moment is in units of weight * length."""
    c, s = math.cos(theta), math.sin(theta)
    sx, sy, sm = _CUBE.T
    return physics.weight * np.column_stack([c * sx + s * sy, c * sy - s * sx, length * sm])


def _supplied_wrench(physics: Physics, theta: float, v) -> np.ndarray:
    """The wrench the contacts supply in the undisturbed motion: (R^T (0, weight), 0) against gravity in the vertical
    plane; A^-1 v / |v|_A^-1 against the table's friction at twist v in the tabletop plane (zero at rest)."""
    if physics.plane == "tabletop":
        return _limit_surface_gradient(physics, np.asarray(v, dtype=float))
    return _gravity_wrench(physics, theta)


def _margin_problem(physics: Physics, theta: float, finger_points, finger_normals, env_points, env_normals, modes,
                    v, length: float) -> tuple[_Forces, np.ndarray, np.ndarray]:
    """The force columns of the mode, the supplied wrench w and the 8 disturbance vertices d_k."""
    env = _contacts(env_points, env_normals)
    _check_modes(env, modes)
    forces = _force_model(physics, _contacts(finger_points, finger_normals), env, tuple(modes))
    return forces, _supplied_wrench(physics, theta, v), _disturbances(physics, theta, length)


def stability_margin(physics: Physics, theta: float, finger_points, finger_normals, env_points, env_normals, modes,
                     v, *, length: float) -> float | None:
    """The motion's stability margin: the largest rho >= 0 such that the contacts, in their modes with the same
    friction cones and finger limits, balance w + d for every disturbance d of the cube rho * _disturbances.

    A convex set holds the cube iff it holds its vertices d_k, so this is one LP over 8 copies of the force columns:
    max rho  s.t.  W alpha_k = w + rho d_k,  G alpha_k <= h,  alpha_k >= 0  (k = 1..8). Returns inf when rho is
    unbounded (the contacts resist every disturbance), None when even w alone cannot be balanced or the LP fails.
    """
    forces, w, d = _margin_problem(physics, theta, finger_points, finger_normals, env_points, env_normals, modes, v,
                                   length)
    n, k = len(d), len(forces.weight)
    cost = np.zeros(n * k + 1)
    cost[-1] = -1.0
    A = np.hstack([np.kron(np.eye(n), forces.wrench), -d.reshape(-1, 1)])
    G = np.hstack([np.kron(np.eye(n), forces.G), np.zeros((n * len(forces.G), 1))])
    result = linprog(cost, A_ub=G if len(G) else None, b_ub=np.tile(forces.h, n) if len(G) else None,
                     A_eq=A, b_eq=np.tile(w, n), bounds=(0.0, None), method="highs",
                     options={"presolve": False})  # HiGHS's presolve may leave "unbounded or infeasible" open
    if result.status == 3:
        return math.inf
    return max(0.0, float(result.x[-1])) if result.status == 0 else None


def margin_reaches(physics: Physics, theta: float, finger_points, finger_normals, env_points, env_normals, modes,
                   v, radius: float, *, length: float, solver: str = DEFAULT_SOLVER) -> bool:
    """Whether stability_margin(...) >= radius, by balancing the 8 loads w + radius d_k one least-force QP each
    (cheaper than the LP; stops at the first load the contacts cannot balance)."""
    forces, w, d = _margin_problem(physics, theta, finger_points, finger_normals, env_points, env_normals, modes, v,
                                   length)
    return all(_least_forces(forces, w + radius * dk, solver) is not None for dk in d)
