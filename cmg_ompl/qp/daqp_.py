"""The DAQP backend (dual active set), which takes the QP layout as it is."""

from __future__ import annotations

import daqp
import numpy as np

from cmg_ompl.qp.problem import QP


def solve(qp: QP) -> np.ndarray | None:
    """The minimiser of qp by daqp.solve; its exit flags > 0 mean solved, anything else None."""
    n = len(qp.q)
    sense = np.zeros(len(qp.upper), dtype=np.intc)
    sense[n:n + qp.n_eq] = 5  # DAQP's "equality" flag
    x, _, exitflag, _ = daqp.solve(qp.P, qp.q, qp.C, qp.upper, qp.lower, sense)
    return x if exitflag > 0 else None
