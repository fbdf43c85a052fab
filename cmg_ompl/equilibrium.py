"""Static equilibrium by linear programming: can admissible contact forces supply a wrench?

One piece of physics serves three callers, so that they cannot disagree: the verifier (every motion step, every
relocation, the first and the last pose), task validation (a start nothing holds is refused) and the search's goal
test (a node reaches the goal only if it is held there). It calls HiGHS through highspy, with the options of
scipy's `linprog(method="highs")`, and shares nothing with the planner's QPs; highspy imports in a few
milliseconds where scipy.optimize takes most of a second.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import highspy
import numpy as np
from numpy.typing import ArrayLike

from .contact_models import coulomb_generators
from .mechanics import Physics
from .modes import Mode

if TYPE_CHECKING:
    from .problem import Problem

EQUILIBRIUM_SLACK = 1e-4
"""Largest wrench residual of a balance, relative to 1 + weight: 1e-3 for a weight of 10. The planner accepts QP
residuals of 1e-6 relative to 1 + its largest bound (up to 1e-4 with a finger limit of 100), and its tabletop forces
are rescaled after the solve, which scales the residual too; a real violation (a finger pulling, a force limit or
friction cone exceeded by 1 %) leaves a residual of 1e-2 of the load or more."""

def load_wrench(physics: Physics, theta: float, xi: np.ndarray | None) -> np.ndarray:
    """The body-frame wrench the contacts must supply at angle theta and twist xi (None: at rest), as the plane
    model gives it (planes.Plane.load_wrench)."""
    return physics.plane.load_wrench(physics, theta, xi)


def _force_directions(normals: np.ndarray, generators) -> tuple[list[int], np.ndarray]:
    """The cone generators each contact's force is a nonnegative combination of (generators(i, n) for contact i with
    normal n), and the contact each belongs to."""
    owners, directions = [], []
    for i, n in enumerate(np.asarray(normals, dtype=float).reshape(-1, 2)):
        for direction in generators(i, n):
            owners.append(i)
            directions.append(direction)
    return owners, np.array(directions).reshape(-1, 2)


def _wrench_columns(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(3, m): the wrench (f_x, f_y, p_x f_y - p_y f_x) of each unit generator f applied at its point p."""
    moments = points[:, 0] * directions[:, 1] - points[:, 1] * directions[:, 0]
    return np.vstack([directions.T, moments])


def balance_residual(physics: Physics, finger_points: ArrayLike, finger_normals: ArrayLike, env_points: ArrayLike,
                     env_normals: ArrayLike, env_modes: tuple[Mode, ...], wrench: np.ndarray) -> float:
    """min ||sum of contact wrenches - wrench||_inf over admissible forces, by linear programming (inf if HiGHS
    fails).

    Forces are nonnegative amounts of cone generators (_force_directions): the finger model's (today sticking with
    mu_finger, f_n = the sum of a finger's amounts <= its limit), environment contacts Coulomb by env_modes with
    mu_env.
    Object frame; wrenches about the object's origin.
    """
    finger_points = np.asarray(finger_points, dtype=float).reshape(-1, 2)
    env_points = np.asarray(env_points, dtype=float).reshape(-1, 2)
    finger = physics.finger
    finger_owners, finger_dirs = _force_directions(finger_normals, lambda i, n: finger.generators(n))
    env_owners, env_dirs = _force_directions(env_normals,
                                             lambda i, n: coulomb_generators(n, env_modes[i], physics.mu_env))
    columns = np.hstack([_wrench_columns(finger_points[finger_owners], finger_dirs),
                         _wrench_columns(env_points[env_owners], env_dirs)])
    m = columns.shape[1]
    residual = -np.ones((3, 1))
    a_ub = [np.hstack([columns, residual]), np.hstack([-columns, residual])]
    b_ub = [wrench, -wrench]
    if math.isfinite(finger.normal_limit):
        limits = np.zeros((len(finger_points), m + 1))
        limits[finger_owners, np.arange(len(finger_owners))] = 1.0
        a_ub.append(limits)
        b_ub.append(np.full(len(finger_points), finger.normal_limit))
    cost = np.zeros(m + 1)
    cost[-1] = 1.0
    return _least_cost(cost, np.vstack(a_ub), np.concatenate(b_ub))


def _least_cost(cost: np.ndarray, a_ub: np.ndarray, b_ub: np.ndarray) -> float:
    """min cost x s.t. a_ub x <= b_ub, x >= 0 by HiGHS (dual simplex, presolve on, as scipy's linprog passes it);
    inf unless HiGHS reports an optimum."""
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = len(cost), len(b_ub)
    lp.col_cost_ = cost
    lp.col_lower_ = np.zeros(len(cost))
    lp.col_upper_ = np.full(len(cost), highspy.kHighsInf)
    lp.row_lower_ = np.full(len(b_ub), -highspy.kHighsInf)
    lp.row_upper_ = b_ub
    columns, rows = np.nonzero(a_ub.T)  # column-wise nonzeros, as scipy's csc_array stores them
    matrix = lp.a_matrix_
    matrix.format_ = highspy.MatrixFormat.kColwise
    matrix.num_col_, matrix.num_row_ = lp.num_col_, lp.num_row_
    matrix.start_ = np.searchsorted(columns, np.arange(len(cost) + 1)).astype(np.int32)
    matrix.index_ = rows.astype(np.int32)
    matrix.value_ = a_ub[rows, columns]
    highs = highspy._Highs()  # the bare bindings, as scipy uses them: Highs() sets up 30 callbacks per LP
    highs.setOptionValue("output_flag", False)
    highs.setOptionValue("presolve", "on")
    highs.setOptionValue("simplex_strategy", int(highspy.simplex_constants.SimplexStrategy.kSimplexStrategyDual))
    highs.passModel(lp)
    highs.run()
    if highs.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return math.inf
    return float(highs.getInfo().objective_function_value)


def slack(physics: Physics) -> float:
    """The residual a balance may leave: EQUILIBRIUM_SLACK (1 + weight)."""
    return EQUILIBRIUM_SLACK * (1.0 + physics.weight)


def rest_residual(problem: Problem, physics: Physics, q: ArrayLike, finger_points: ArrayLike, finger_normals: ArrayLike
                 ) -> float:
    """balance_residual of the object at rest at pose q: the given fingers (object frame) and every environment
    contact the geometry detects at q, all sticking, against the load at rest (gravity; on the table, nothing)."""
    q = np.asarray(q, dtype=float)
    contacts = problem.environment.contacts(problem.obj, q).in_object_frame(q)
    return balance_residual(physics, finger_points, finger_normals, contacts.points, contacts.normals,
                            (Mode.FIXED,) * len(contacts), load_wrench(physics, float(q[2]), None))


def held(problem: Problem, physics: Physics, q: ArrayLike, finger_points: ArrayLike, finger_normals: ArrayLike) -> bool:
    """Whether the object can rest at q under these fingers and the environment (rest_residual within slack)."""
    return rest_residual(problem, physics, q, finger_points, finger_normals) <= slack(physics)
