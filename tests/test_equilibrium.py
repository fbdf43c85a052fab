"""Equilibrium's linear programs through highspy answer as scipy's linprog(method="highs") does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from cmg_ompl.equilibrium import _least_cost, balance_residual, load_wrench
from cmg_ompl.mechanics import Physics
from cmg_ompl.modes import Mode

VERTICAL = Physics("vertical", 10.0, 0.3, 0.8, 6.0, 0.0, 0.0)


def scipy_least_cost(cost, a_ub, b_ub) -> float:
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=(0.0, None), method="highs")
    return float(result.fun) if result.status == 0 else math.inf


def test_least_cost_agrees_with_scipy_on_random_lps():
    rng = np.random.default_rng(0)
    outcomes = set()
    for _ in range(300):
        n, rows = rng.integers(2, 12), rng.integers(3, 10)
        a_ub = rng.normal(size=(rows, n))
        a_ub[rng.random(a_ub.shape) < 0.2] = 0.0
        cost, b_ub = rng.normal(size=n), rng.normal(size=rows)
        expected = scipy_least_cost(cost, a_ub, b_ub)
        outcomes.add(math.isfinite(expected))
        assert _least_cost(cost, a_ub, b_ub) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert outcomes == {True, False}  # optima and infeasible or unbounded programs both occurred


def test_balance_residual_of_a_block_on_the_floor_and_of_one_pushed_down_in_the_air():
    weight = load_wrench(VERTICAL, 0.0, None)
    finger = ([[0.0, 0.5]], [[0.0, -1.0]])  # on the top edge, pushing down
    floor = np.array([[-0.5, -0.5], [0.5, -0.5]])
    on_floor = balance_residual(VERTICAL, *finger, floor, [[0.0, 1.0]] * 2, (Mode.FIXED, Mode.FIXED), weight)
    in_air = balance_residual(VERTICAL, *finger, np.zeros((0, 2)), np.zeros((0, 2)), (), weight)
    assert on_floor == pytest.approx(0.0, abs=1e-9)
    assert in_air == pytest.approx(VERTICAL.weight)  # nothing supplies the upward force: the best is no force
