"""The QP type every backend solves, in DAQP's layout, and its assembly from Python lists."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class QP(NamedTuple):
    """min 1/2 x^T P x + q^T x  s.t.  C[:n_eq] x = b,  C[n_eq:] x <= h,  x[n_free:] >= 0, in DAQP's layout
    lower <= (x, C x) <= upper: upper = (inf, b, h), lower = (-inf for the n_free free variables, 0, -inf for every
    row; DAQP reads an equality's bound from upper only, and with lower = b there it answers some degenerate problems
    differently). scale = 1 + the largest |b_i|, |h_i|."""

    P: np.ndarray
    q: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    n_eq: int
    n_free: int
    scale: float

    def violation(self, x: np.ndarray) -> float:
        """The largest constraint violation of x relative to scale; inf if x is not finite."""
        values = x.tolist()
        if not math.isfinite(sum(values)):
            return math.inf
        r = (self.C.dot(x) - self.upper[len(values):]).tolist()  # C.dot is faster than @ on small arrays
        return max(max(r), -min([0.0, *r[:self.n_eq], *values[self.n_free:]])) / self.scale


def assemble(diagonal: list[float], q: list[float], C: list[float], b: list[float], h: list[float],
             n_free: int) -> QP:
    """The QP with  P = diag(diagonal),  C[:len(b)] x = b,  C[len(b):] x <= h  and  x[n_free:] >= 0, from Python
    lists (C by rows): q, C and the bounds are views of one array, converted at once."""
    n, bounds = len(q), b + h
    m = len(bounds)
    P = np.zeros(n * n)
    P[:: n + 1] = diagonal
    lower = [-math.inf] * n_free + [0.0] * (n - n_free) + [-math.inf] * m
    values = np.array(q + C + lower + [math.inf] * n + bounds, dtype=float)
    c = n + m * n
    scale = 1.0 + max(map(abs, bounds), default=0.0)
    return QP(P.reshape(n, n), values[:n], values[n:c].reshape(m, n), values[c:c + n + m], values[c + n + m:],
              len(b), n_free, scale)
