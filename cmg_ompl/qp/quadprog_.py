"""The quadprog backend (Goldfarb-Idnani dual active set)."""

from __future__ import annotations

import numpy as np
import quadprog

from cmg_ompl.qp.problem import QP

QUADPROG_SLACK = 1e-10
"""quadprog has no feasibility tolerance: at a degenerate optimum (e.g. at rest, every cone at its apex) it adds a
constraint violated only by rounding, finds it dependent on the active set and reports "inconsistent". Relaxing each
inequality by this much (relative to 1 + |bound|), far below QP_RESIDUAL, prevents those false infeasibilities."""


def solve(qp: QP) -> np.ndarray | None:
    """The minimiser of qp by quadprog.solve_qp, each inequality h_i relaxed to h_i + QUADPROG_SLACK (1 + |h_i|) and
    the bounds x_i >= l_i as rows -x_i <= -l_i; None when it raises "constraints are inconsistent"."""
    n, e = len(qp.q), qp.n_eq
    bounded = np.isfinite(qp.lower[:n])
    rows = np.concatenate([qp.C, -np.eye(n)[bounded]])
    upper = np.concatenate([qp.upper[n:], -qp.lower[:n][bounded]])
    upper[e:] += QUADPROG_SLACK * (1.0 + np.abs(upper[e:]))
    try:
        return quadprog.solve_qp(qp.P, -qp.q, -rows.T, -upper, e)[0]
    except ValueError as error:
        if "constraints are inconsistent" in str(error):
            return None
        raise
