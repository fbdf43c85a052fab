"""Any other solver, through qpsolvers.solve_qp with its default settings."""

from __future__ import annotations

import numpy as np
import qpsolvers

from cmg_ompl.qp.problem import QP


def solve(qp: QP, solver: str) -> np.ndarray | None:
    """The minimiser of qp by qpsolvers.solve_qp(solver=solver); None or a SolverError means no answer. A solver
    whose default accuracy is looser than QP_RESIDUAL (e.g. proxqp there, eps_abs 1e-3) fails the answer check."""
    n, e = len(qp.q), qp.n_eq
    try:
        return qpsolvers.solve_qp(qp.P, qp.q, qp.C[e:], qp.upper[n + e:], qp.C[:e], qp.upper[n:n + e],
                                  lb=qp.lower[:n], solver=solver)
    except qpsolvers.SolverError:
        return None
