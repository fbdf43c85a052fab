"""Finger sampling, world points and the workspace/clearance test (cmg_ompl.fingers)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cmg_ompl.fingers import Finger, FingerSampler, allowed_edges, finger_arrays, finger_world_points, fingers_ok
from cmg_ompl.contacts import Environment
from cmg_ompl.polygons import Polygon

T_SHAPE = [(-0.5, 0.0), (-0.5, 0.5), (0.5, 0.5), (0.5, 0.0), (0.25, 0.0), (0.25, -0.5), (-0.25, -0.5), (-0.25, 0.0)]


def stand_in(obj: Polygon, obstacles=(), size=0.2, forbidden=(), workspaces=None) -> SimpleNamespace:
    """A problem-like object with the attributes fingers.py reads."""
    return SimpleNamespace(obj=obj, environment=Environment(list(obstacles)),
                           fingers=SimpleNamespace(count=2, size=size, forbidden_edges=tuple(forbidden),
                                                   workspaces=workspaces))


def test_sampling_is_uniform_by_edge_length():
    problem = stand_in(Polygon.box(2.0, 0.4))
    fingers = FingerSampler(problem).sample(np.random.default_rng(0), list(range(4000)))
    edges = np.array([f.edge for f in fingers])
    assert np.mean((edges == 0) | (edges == 2)) == pytest.approx(2.0 / 2.4, abs=0.02)  # 3.4 sigma
    bottom = np.array([f.point[0] for f in fingers if f.edge == 0])
    assert bottom.min() >= -1.0 and bottom.max() <= 1.0
    assert np.mean(bottom < 0.0) == pytest.approx(0.5, abs=0.03)


def test_samples_lie_on_their_edge_with_its_inward_normal():
    obj = Polygon(np.array(T_SHAPE))
    fingers = FingerSampler(stand_in(obj)).sample(np.random.default_rng(3), list(range(500)))
    points, normals = finger_arrays(fingers)
    edges = np.array([f.edge for f in fingers])
    along = np.einsum("ij,ij->i", points - obj.edge_starts[edges], obj.edge_directions[edges])
    across = np.einsum("ij,ij->i", points - obj.edge_starts[edges], obj.outward_normals[edges])
    assert np.all(along >= 0.0) and np.all(along <= obj.edge_lengths[edges])
    np.testing.assert_allclose(across, 0.0, atol=1e-12)
    np.testing.assert_array_equal(normals, obj.inward_normals[edges])
    assert set(edges.tolist()) == set(range(8))


def test_forbidden_edges_are_never_sampled():
    problem = stand_in(Polygon.box(2.0, 0.4), forbidden=(0, 2))
    np.testing.assert_array_equal(allowed_edges(problem), [1, 3])
    edges = np.array([f.edge for f in FingerSampler(problem).sample(np.random.default_rng(1), list(range(1000)))])
    assert set(edges.tolist()) == {1, 3}
    assert np.mean(edges == 1) == pytest.approx(0.5, abs=0.05)


def test_every_edge_forbidden_is_an_error():
    with pytest.raises(ValueError, match="forbidden"):
        FingerSampler(stand_in(Polygon.box(1.0, 1.0), forbidden=(0, 1, 2, 3)))


def test_sampling_is_deterministic_for_a_seed_and_keeps_the_indices():
    problem = stand_in(Polygon.box(1.0, 1.0))
    first = FingerSampler(problem).sample(np.random.default_rng(42), [1, 0])
    assert first == FingerSampler(problem).sample(np.random.default_rng(42), [1, 0])
    assert first != FingerSampler(problem).sample(np.random.default_rng(43), [1, 0])
    assert [f.index for f in first] == [1, 0]
    assert FingerSampler(problem).sample(np.random.default_rng(0), []) == ()


def test_world_points_move_with_the_object():
    fingers = (Finger(0, 1, (0.5, 0.0), (-1.0, 0.0)), Finger(1, 2, (0.0, 0.5), (0.0, -1.0)))
    world = finger_world_points(fingers, [1.0, 2.0, math.pi / 2])
    np.testing.assert_allclose(world, [[1.0, 2.5], [0.5, 2.0]], atol=1e-12)
    assert finger_world_points((), [0.0, 0.0, 0.0]) == []


def test_workspaces_confine_each_finger_to_its_own_box():
    # P6: finger 0 owns the left half of the hand, finger 1 the right half (docs/original_code.md §1.8).
    problem = stand_in(Polygon(np.array(T_SHAPE)), workspaces=((-1.5, -1.5, 0.0, 1.5), (0.0, -1.5, 1.5, 1.5)))
    left, right = Finger(0, 0, (-0.5, 0.25), (1.0, 0.0)), Finger(1, 2, (0.5, 0.25), (-1.0, 0.0))
    env = problem.environment
    assert fingers_ok(problem, env, (left, right), [0.0, 0.0, 0.0])
    assert not fingers_ok(problem, env, (left, right), [0.0, 0.0, math.pi])  # the grasp flipped over
    assert not fingers_ok(problem, env, (left,), [1.0, 0.0, 0.0])
    assert fingers_ok(problem, env, (left,), [0.5, 0.0, 0.0])  # exactly on the boundary x = 0
    assert not fingers_ok(problem, env, (left,), [0.0, 1.26, 0.0])
    assert fingers_ok(problem, env, (), [0.0, 0.0, 0.0])


def test_finger_squares_must_clear_the_environment():
    # P3: a 0.78 x 2 box on the floor between two neighbours, 0.11 gaps on both sides (problems/p3_unpacking.toml).
    obstacles = [Polygon.aabb(-2.0, -2.0, 2.0, -1.0), Polygon.aabb(-2.0, -1.0, -1.0, 1.0),
                 Polygon.aabb(0.0, -1.0, 2.0, 1.0)]
    side = Finger(0, 1, (0.39, 0.0), (-1.0, 0.0))
    q = [-0.5, 0.0, 0.0]
    wide, narrow = stand_in(Polygon.box(0.78, 2.0), obstacles, size=0.25), stand_in(Polygon.box(0.78, 2.0), obstacles)
    assert not fingers_ok(wide, wide.environment, (side,), q)  # 0.125 > 0.11: into the neighbour
    assert fingers_ok(narrow, narrow.environment, (side,), q)  # 0.1 < 0.11: fits
    assert fingers_ok(wide, wide.environment, (side,), [-0.5, 2.5, 0.0])  # lifted out of the gap
    bottom = Finger(1, 0, (0.0, -1.0), (0.0, 1.0))
    assert not fingers_ok(narrow, narrow.environment, (bottom,), q)  # half of it in the floor
