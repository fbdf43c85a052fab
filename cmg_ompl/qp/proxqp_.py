"""The ProxQP backend (ProxSuite's dense augmented Lagrangian solver)."""

from __future__ import annotations

import numpy as np
import proxsuite

from cmg_ompl.qp.problem import QP

PROXQP_EPS_ABS = 1e-8
"""ProxQP's absolute stopping tolerance; its default (1e-3 through qpsolvers) is far looser than QP_RESIDUAL."""


def solve(qp: QP) -> np.ndarray | None:
    """The minimiser of qp by ProxQP dense, solved to PROXQP_EPS_ABS; None unless it reports PROXQP_SOLVED.

    The bounds go in as box constraints: as rows of C, ProxQP calls more feasible problems primal infeasible. Its
    infeasibility test (eps_primal_inf 1e-4) still misjudges about 1 in 100 random contact problems; tightening it
    makes infeasible problems run 10^4 iterations."""
    n, e = len(qp.q), qp.n_eq
    result = proxsuite.proxqp.dense.solve(
        qp.P, qp.q, qp.C[:e], qp.upper[n:n + e], qp.C[e:], qp.lower[n + e:], qp.upper[n + e:],
        l_box=qp.lower[:n], u_box=qp.upper[:n], eps_abs=PROXQP_EPS_ABS, eps_rel=0.0,
    )
    return result.x if result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED else None
