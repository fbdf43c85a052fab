"""Small dense QPs and their solvers: the QP type (problem.py), one module per backend, and `solve`, which
dispatches to them and checks every answer.

daqp (daqp_.py), proxqp (proxqp_.py) and quadprog (quadprog_.py) are called directly, since qpsolvers' conversions
cost more than these small QPs; any other name goes through qpsolvers (qpsolvers_.py). A backend's module, and with
it its solver library, is imported the first time that solver is asked for.
"""

from __future__ import annotations

import functools
import importlib
import logging
from typing import Callable

import numpy as np

from cmg_ompl.qp.problem import QP
from cmg_ompl.tolerances import QP_RESIDUAL

log = logging.getLogger(__name__)

DEFAULT_SOLVER = "daqp"
"""The default QP backend: daqp was the fastest here and agreed with quadprog on 2000 random cases, where proxqp
(ProxSuite) was 3x slower and called about 1% of feasible problems infeasible (benchmarks/bench_qp.py)."""

Backend = Callable[[QP], np.ndarray | None]

_DIRECT = {"daqp": "daqp_", "proxqp": "proxqp_", "quadprog": "quadprog_"}
"""The backend module of each solver called directly; every other name goes through qpsolvers_."""

DIRECT_SOLVERS: tuple[str, ...] = tuple(_DIRECT)
"""The solvers called directly, without qpsolvers."""

_BACKENDS: dict[str, Backend] = {}
"""The backend of each solver asked for so far (see backend)."""

_LOGGED_ERRORS: set[tuple[str, type]] = set()


def backend(solver: str) -> Backend:
    """The function mapping a QP to the minimiser `solver` finds (None: no answer), imported on first use."""
    found = _BACKENDS.get(solver)
    if found is None:
        if solver in _DIRECT:
            found = importlib.import_module(f"{__name__}.{_DIRECT[solver]}").solve
        else:
            found = functools.partial(importlib.import_module(f"{__name__}.qpsolvers_").solve, solver=solver)
        _BACKENDS[solver] = found
    return found


def solve(qp: QP, solver: str) -> np.ndarray | None:
    """The minimiser of qp, or None if the solver fails or its answer violates a constraint by > QP_RESIDUAL.

    A backend that raises is a failed solve too: the error is logged (once per solver and error type) and the
    problem counts as infeasible, so a faulty solver makes the planner report failure instead of crashing."""
    function = backend(solver)
    try:
        x = function(qp)
    except Exception as error:  # any fault of a third-party solver is an infeasible answer, logged
        _log_solver_error(solver, error)
        return None
    if x is None or not qp.violation(x) <= QP_RESIDUAL:  # "not <=" also rejects NaN
        return None
    return x


def _log_solver_error(solver: str, error: Exception) -> None:
    """Warn about a solver's exception the first time that solver raises that type of error."""
    if (solver, type(error)) not in _LOGGED_ERRORS:
        _LOGGED_ERRORS.add((solver, type(error)))
        log.warning("QP backend %r raised %s: %s; treating its problems as infeasible", solver,
                    type(error).__name__, error)
