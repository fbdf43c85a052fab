"""Static equilibrium by the LP: highspy answers as scipy's linprog(method="highs") does, and the balances of
docs/original_code.md §3.3 (the original's static_equilibrium rows) come out as recorded there."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from cmg_ompl.contact_models import PointFinger
from cmg_ompl.equilibrium import _least_cost, balance_residual, load_wrench, slack
from cmg_ompl.mechanics import Physics
from cmg_ompl.modes import Mode
from cmg_ompl.planes import TABLETOP, VERTICAL as VERTICAL_PLANE

FLOOR, LEFT_WALL, FROM_RIGHT, FROM_LEFT, FROM_ABOVE = (0, 1), (1, 0), (-1, 0), (1, 0), (0, -1)


def vertical(f_max=math.inf, mu_env=0.3, mu_finger=0.8) -> Physics:
    """The original's vertical-plane constants (docs/original_code.md §1.0): weight 10, mu_env 0.3, mu_finger 0.8."""
    return Physics(VERTICAL_PLANE, 10.0, mu_env, PointFinger(mu_finger, f_max), 0.0, 0.0)


VERTICAL = vertical(6.0)


def residual(physics: Physics, fingers, env, theta: float = 0.0) -> float:
    """balance_residual at rest with fingers and env [(point, normal)], every env contact sticking."""
    def arrays(contacts):
        return (np.array([p for p, _ in contacts], dtype=float).reshape(-1, 2),
                np.array([n for _, n in contacts], dtype=float).reshape(-1, 2))
    return balance_residual(physics, *arrays(fingers), *arrays(env), (Mode.FIXED,) * len(env),
                            load_wrench(physics, theta, None))


def holds(physics: Physics, fingers, env, theta: float = 0.0) -> bool:
    """Whether the contacts hold the object at rest: the residual within slack, as equilibrium.held decides."""
    return residual(physics, fingers, env, theta) <= slack(physics)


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


# ---------------------------------------------------------------- docs/original_code.md §3.3, static equilibrium

PINCH = [((0.5, 0.0), FROM_RIGHT), ((-0.5, 0.0), FROM_LEFT)]
WALL = [((-0.5, 0.2), LEFT_WALL), ((-0.5, -0.2), LEFT_WALL)]
BLADE_FLOOR = [((-1.0, -0.2), FLOOR), ((1.0, -0.2), FLOOR)]

FACTS_EQUILIBRIUM_ROWS = {
    "blade on table": (math.inf, [], BLADE_FLOOR, True),
    "blade on table, finger on top": (15, [((-0.9, 0.2), FROM_ABOVE)], BLADE_FLOOR, True),
    "pinch f_max 6": (6, PINCH, [], False),
    "pinch f_max 6.25 (boundary)": (6.25, PINCH, [], True),
    "pinch f_max 6.3": (6.3, PINCH, [], True),
    "pinch f_max 10": (10, PINCH, [], True),
    "against wall, no fingers": (math.inf, [], WALL, False),
    "against wall, finger f_max 100": (100, [((0.5, 0.0), FROM_RIGHT)], WALL, True),
    "against wall, finger f_max 10 (boundary)": (10, [((0.5, 0.0), FROM_RIGHT)], WALL, True),
    "against wall, finger f_max 9": (9, [((0.5, 0.0), FROM_RIGHT)], WALL, False),
}


@pytest.mark.parametrize("row", FACTS_EQUILIBRIUM_ROWS)
def test_facts_static_equilibrium_rows(row):
    f_max, fingers, env, expected = FACTS_EQUILIBRIUM_ROWS[row]
    assert holds(vertical(f_max), fingers, env) is expected


@pytest.mark.parametrize(("fingers", "env", "boundary", "deficit"), [
    (PINCH, [], 6.25, 1e-3),                         # 2 * 0.8 * f_max = 10: 1e-4 less leaves 1.6 * 6.25e-4
    ([((0.5, 0.0), FROM_RIGHT)], WALL, 10.0, None),  # moment: (a - 5) = 0.2 (N1 - N2) <= 0.2 f_max, 10 - a <= 3
])
def test_equilibrium_boundaries_are_sharp(fingers, env, boundary, deficit):
    """At the boundary and 1e-4 relative above it the contacts balance the weight exactly; 1e-4 below they leave a
    residual (the pinch's 1e-3 unsupported weight)."""
    assert residual(vertical(boundary), fingers, env) == pytest.approx(0.0, abs=1e-9)
    assert residual(vertical(boundary * (1 + 1e-4)), fingers, env) == pytest.approx(0.0, abs=1e-9)
    below = residual(vertical(boundary * (1 - 1e-4)), fingers, env)
    assert below > 1e-5
    if deficit is not None:
        assert below == pytest.approx(deficit, rel=1e-6)


def test_equilibrium_in_the_tabletop_plane_is_always_true():
    def tabletop(f_max=math.inf) -> Physics:
        return Physics(TABLETOP, 10.0, 0.3, PointFinger(0.8, f_max), 3.0, 3.0 * 0.38)
    assert holds(tabletop(f_max=1e-3), [], [])
    assert holds(tabletop(), [((0.5, 0.0), FROM_RIGHT)], [((-0.5, 0.0), LEFT_WALL)])


def test_equilibrium_of_a_free_block_is_false():
    assert not holds(vertical(), [], [])



def test_block_on_a_slope_sticks_only_above_tan_30():
    floor = [((-0.5, -0.2), FLOOR), ((0.5, -0.2), FLOOR)]
    assert holds(vertical(mu_env=0.58), [], floor, theta=math.pi / 6)
    assert not holds(vertical(mu_env=0.57), [], floor, theta=math.pi / 6)
