"""SE(2) helpers: round trips and reference values (cmg_ompl.se2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cmg_ompl import se2

RNG = np.random.default_rng(2021)
POSES = np.column_stack([RNG.uniform(-3, 3, (20, 2)), RNG.uniform(-3.0, 3.0, 20)])
TWISTS = np.column_stack([RNG.uniform(-2, 2, (20, 2)), RNG.uniform(-3.0, 3.0, 20)])


def same_pose(a, b) -> None:
    """Equal translations and equal angles modulo 2 pi."""
    np.testing.assert_allclose(a[:2], b[:2], atol=1e-12)
    assert abs(float(se2.wrap_angle(a[2] - b[2]))) < 1e-12


def test_wrap_angle_range():
    wrapped = se2.wrap_angle(np.array([-math.pi, math.pi, 3 * math.pi + 0.1, -0.1]))
    np.testing.assert_allclose(wrapped, [-math.pi, -math.pi, -math.pi + 0.1, -0.1])


@pytest.mark.parametrize("k", range(20))
def test_exp_log_round_trips(k):
    same_pose(se2.exp(se2.log(POSES[k])), POSES[k])
    np.testing.assert_allclose(se2.log(se2.exp(TWISTS[k])), TWISTS[k], atol=1e-12)


@pytest.mark.parametrize("k", range(20))
def test_compose_inverse_and_points(k):
    q, r = POSES[k], POSES[(k + 1) % 20]
    same_pose(se2.compose(q, se2.inverse(q)), np.zeros(3))
    same_pose(se2.compose(se2.inverse(q), se2.compose(q, r)), r)
    points = RNG.uniform(-1, 1, (5, 2))
    np.testing.assert_allclose(se2.to_object(q, se2.to_world_arrays(q, points)), points, atol=1e-12)
    np.testing.assert_allclose(se2.to_world_arrays(se2.compose(q, r), points),
                               se2.to_world_arrays(q, se2.to_world_arrays(r, points)), atol=1e-12)
    np.testing.assert_allclose(se2.to_world(q, points.tolist()), se2.to_world_arrays(q, points), atol=1e-12)


@pytest.mark.parametrize("k", range(20))
def test_body_twist_then_step_reaches_the_target(k):
    q, r = POSES[k], POSES[(k + 3) % 20]
    xi = se2.body_twist(q, r)
    same_pose(se2.step(q, xi), r)
    assert -math.pi <= xi[2] < math.pi
    same_pose(se2.interpolate(q, r, 0.0), q)
    same_pose(se2.interpolate(q, r, 1.0), r)


def test_exp_reference_values():
    # A quarter turn about the point (0, 1) of the body: the twist (1, 0, 1) * pi / 2.
    np.testing.assert_allclose(se2.exp([math.pi / 2, 0.0, math.pi / 2]), [1.0, 1.0, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(se2.exp([0.3, -0.2, 0.0]), [0.3, -0.2, 0.0])
    np.testing.assert_allclose(se2.exp([0.3, -0.2, 1e-12]), [0.3, -0.2, 1e-12], atol=1e-12)


def test_world_velocity_matches_a_small_step():
    q, xi, h = POSES[0], TWISTS[0], 1e-6
    np.testing.assert_allclose((se2.step(q, h * xi) - q) / h, se2.world_velocity(q, xi), atol=1e-5)


def test_distance_is_paper_eq_8():
    assert se2.distance([0, 0, 3.0], [3, 4, -3.0], w_r=2.0) == pytest.approx(5.0 + 2.0 * (2 * math.pi - 6.0))
