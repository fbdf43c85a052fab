"""The penetration depth (cmg_ompl.depth through Environment.penetration) against brute-force references, and its
properties: rigid-motion invariance, zero exactly when apart or touching, growth along a ray into an obstacle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from cmg_ompl.contacts import Environment
from cmg_ompl import se2
from cmg_ompl.depth import convex_pieces, lowest_along
from cmg_ompl.polygons import Polygon
from cmg_ompl.tolerances import PENETRATION
from tests.depth_reference import directional_mtd, minkowski_mtd, triangles

T_PART = np.array([(-0.15, -0.73), (0.15, -0.73), (0.15, 0.07), (0.6, 0.07), (0.6, 0.37), (-0.6, 0.37), (-0.6, 0.07),
                   (-0.15, 0.07)])
PILLAR = Polygon.aabb(2.6, 1.2, 3.4, 2.8)
L_BRACKET = np.array([(-0.4342, -0.3342), (0.7658, -0.3342), (0.7658, -0.0342), (-0.1342, -0.0342),
                      (-0.1342, 0.6658), (-0.4342, 0.6658)])
U_CUP = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (0.6, 1.0), (0.6, -0.6), (-0.6, -0.6), (-0.6, 1.0),
                  (-1.0, 1.0)])
STAR = np.array([((0.5 if k % 2 == 0 else 0.32) * math.cos(k * math.pi / 6),
                  (0.5 if k % 2 == 0 else 0.32) * math.sin(k * math.pi / 6)) for k in range(12)])


def _world_depth(obj: np.ndarray, obstacles: list[np.ndarray], q) -> float:
    return Environment([Polygon(o) for o in obstacles]).penetration(Polygon(obj), q)


def _scenes(rng: np.random.Generator):
    """(name, object vertices, obstacle vertices, pose sampler) scenes, each sampler drawing poses near the
    delicate places: near-parallel crossings at a corner, a thin obstacle through the object, hooks."""
    def near_corner(rng):  # the T's top edge almost flush with the pillar's bottom face, its corner at the corner
        theta = math.pi / 2 + rng.normal(0.0, 0.05)
        return np.array([2.6 + 0.37 + rng.normal(0.0, 0.03), 1.2 - 0.6 + rng.normal(0.0, 0.05), theta])

    def through_pole(rng):
        return np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-math.pi, math.pi)])

    def hooked(rng):  # the L's foot and upright around the corner of a box at the origin
        return np.array([rng.uniform(-0.3, 0.5), rng.uniform(-0.3, 0.5), rng.normal(0.0, 0.3)])

    def anywhere(rng):
        return np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi)])

    box = Polygon.aabb(-1.0, -1.0, 0.0, 0.0).vertices
    return [
        ("T at the pillar's corner", T_PART, [PILLAR.vertices], near_corner),
        ("box through a thin pole", Polygon.box(1.0, 1.0).vertices, [Polygon.aabb(-0.01, -5, 0.01, 5).vertices],
         through_pole),
        ("L hooked on a corner", L_BRACKET, [box], hooked),
        ("star in a cup", STAR, [U_CUP], anywhere),
        ("cup on a star", U_CUP, [STAR], anywhere),
    ]


def test_depth_matches_the_minkowski_reference_on_10000_poses():
    rng = np.random.default_rng(3)
    worst, deep = 0.0, 0
    for name, obj, obstacles, sample in _scenes(rng):
        env, polygon = Environment([Polygon(o) for o in obstacles]), Polygon(obj)
        pieces, solids = triangles(obj), [(shapely.Polygon(o), triangles(o)) for o in obstacles]
        for _ in range(2000):
            q = sample(rng)
            c, s = math.cos(q[2]), math.sin(q[2])
            world = pieces @ np.array([[c, s], [-s, c]]) + q[:2]
            outline = shapely.Polygon(polygon.posed(q))
            expected = max(minkowski_mtd(world, tb) if shapely.intersection(outline, solid).area > 0.0 else 0.0
                           for solid, tb in solids)
            got = env.penetration(polygon, q)
            worst = max(worst, abs(got - expected))
            assert got == pytest.approx(expected, abs=1e-9), (name, q.tolist())
            deep += expected > PENETRATION
    assert deep > 2000  # most scenes reach well past the threshold
    print(f'worst disagreement {worst:.3g}')
    assert worst < 1e-9  # measured: 1.1e-15


def test_penetrates_answers_as_the_exact_depth():
    """Environment.penetrates(q, limit) is exactly whether the exact depth exceeds limit (a vertex's depth answers
    a deep pose): 2,000 poses of every scene, limits 0 to twice PENETRATION."""
    rng = np.random.default_rng(11)
    for name, obj, obstacles, sample in _scenes(rng):
        env, polygon = Environment([Polygon(o) for o in obstacles]), Polygon(obj)
        for _ in range(400):
            q = sample(rng)
            exact = env.penetration(polygon, q)
            for limit in (0.0, 0.5 * PENETRATION, PENETRATION, 2.0 * PENETRATION):
                assert env.penetrates(polygon, q, limit) == (exact > limit), (name, q.tolist(), limit)


def test_depth_matches_the_directional_brute_force():
    # The directional reference is an upper bound, within its direction grid's resolution of the true value.
    rng = np.random.default_rng(8)
    coarse = np.linspace(0.0, 2.0 * math.pi, 121)[:-1]
    worst = 0.0
    for name, obj, obstacles, sample in _scenes(rng):
        polygon, done = Polygon(obj), 0
        while done < 5:
            q = sample(rng)
            world = polygon.posed(q)
            got = _world_depth(obj, obstacles, q)
            if got == 0.0:
                continue
            best = min(coarse, key=lambda a: directional_mtd(world, obstacles[0], np.array([a])))
            fine = best + np.linspace(-0.06, 0.06, 25)
            expected = directional_mtd(world, obstacles[0], np.concatenate([coarse, fine]))
            assert got <= expected + 1e-9, (name, q.tolist())
            worst = max(worst, expected - got)
            done += 1
    print(f'worst directional {worst:.3g}')
    assert worst < 2e-3  # measured: see the note in docs/design.md


def test_the_t_part_at_the_pillar_is_caught():
    # The pose of issue 25: one T vertex 0.0058 inside the pillar, but the T must move 0.031 to get out.
    q = [2.6710, 1.0522, 1.6120]
    depth = Environment([PILLAR]).penetration(Polygon(T_PART), q)
    world = triangles(Polygon(T_PART).posed(q))
    assert depth == pytest.approx(minkowski_mtd(world, triangles(PILLAR.vertices)))
    assert depth > 3 * PENETRATION


def test_convex_pieces_cover_the_polygon():
    for vertices in (T_PART, L_BRACKET, U_CUP, STAR, Polygon.box(1.0, 2.0).vertices):
        pieces = convex_pieces(vertices)
        union = shapely.union_all([shapely.Polygon(p) for p in pieces])
        assert shapely.symmetric_difference(union, shapely.Polygon(vertices)).area < 1e-12
        assert all(shapely.Polygon(p).convex_hull.area == pytest.approx(shapely.Polygon(p).area) for p in pieces)
    assert len(convex_pieces(Polygon.box(1.0, 2.0).vertices)) == 1


def test_lowest_along_matches_dense_sampling():
    """The closed-form least projection of a point moving on an arc, against 1001 samples of the motion, including
    straight motions (omega 0 and 1e-9) and turns close to a half turn."""
    rng = np.random.default_rng(5)
    times = np.linspace(0.0, 1.0, 1001)
    for k in range(120):
        points, directions = rng.normal(size=(5, 2)), rng.normal(size=(3, 2))
        directions /= np.linalg.norm(directions, axis=1)[:, None]
        xi = rng.normal(size=3) * 0.5
        xi[2] = (0.0, 1e-9, 3.0 * math.tanh(xi[2]))[k % 3]
        sampled = np.min([np.array(se2.to_world(se2.exp(t * xi), points)) @ directions.T for t in times], axis=0)
        closed = lowest_along(points, directions, xi)
        assert np.all(closed <= sampled + 1e-9)
        assert np.all(sampled - closed < 1e-5)  # the samples' resolution (2001 samples of a path at most ~3 long)


def test_the_swept_bound_covers_the_depth_along_every_motion():
    """Environment.swept_penetration, and its chord version above it, are at least the exact depth at 21 samples of
    each of 120 motions per scene (up to h = 0.2 long, poses near the delicate places); the bound equals the depth
    where the object is convex and shallow inside a convex obstacle (one separating axis the least throughout, the
    usual contact)."""
    rng = np.random.default_rng(6)
    for name, obj, obstacles, sample in _scenes(rng):
        env, polygon = Environment([Polygon(o) for o in obstacles]), Polygon(obj)
        for _ in range(120):
            q, xi = sample(rng), rng.normal(size=3) * 0.07
            bound = env.swept_penetration(polygon, q, xi)
            sampled = max(env.penetration(polygon, se2.step(q, t * xi)) for t in np.linspace(0.0, 1.0, 21))
            assert env.swept_penetration(polygon, q, xi, arcs=False) >= bound - 1e-12
            assert (env.swept_penetration(polygon, q, xi, within=PENETRATION) <= PENETRATION) == (bound <= PENETRATION)
            assert bound >= sampled - 1e-9, (name, q.tolist(), xi.tolist())
    floor, puck = Environment([Polygon.aabb(-5.0, -1.0, 5.0, 0.0)]), Polygon.box(0.3, 0.3)
    for _ in range(200):
        q = np.array([rng.uniform(-1, 1), 0.15 - rng.uniform(0, PENETRATION), rng.normal(0.0, 0.02)])
        xi = np.array([rng.normal(0.0, 0.2), rng.normal(0.0, 0.003), rng.normal(0.0, 0.01)])
        sampled = max(floor.penetration(puck, se2.step(q, t * xi)) for t in np.linspace(0.0, 1.0, 201))
        assert floor.swept_penetration(puck, q, xi) == pytest.approx(sampled, abs=1e-6)


# --- properties ---------------------------------------------------------------------------------------------------

SHAPES = [T_PART, L_BRACKET, STAR, Polygon.box(1.0, 0.4).vertices]
poses = st.tuples(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-math.pi, math.pi))


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(range(len(SHAPES))), st.sampled_from(range(len(SHAPES))), poses,
       st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi)))
def test_depth_is_invariant_under_moving_the_scene(i, j, q, g):
    obstacle = SHAPES[j] * 1.3
    c, s = math.cos(g[2]), math.sin(g[2])
    moved_obstacle = obstacle @ np.array([[c, s], [-s, c]]) + g[:2]
    x, y = c * q[0] - s * q[1] + g[0], s * q[0] + c * q[1] + g[1]
    assert _world_depth(SHAPES[i], [moved_obstacle], (x, y, q[2] + g[2])) == pytest.approx(
        _world_depth(SHAPES[i], [obstacle], q), abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(range(len(SHAPES))), st.sampled_from(range(len(SHAPES))), poses, st.booleans())
def test_depth_is_zero_exactly_when_apart_or_touching(i, j, q, touch):
    obj, obstacle = Polygon(SHAPES[i]), shapely.Polygon(SHAPES[j] * 1.3)
    q = np.array(q)
    if touch:  # slide the object along y until it just touches the obstacle from above
        world = shapely.Polygon(obj.posed(q))
        top = shapely.bounds(obstacle)[3] - shapely.bounds(world)[1] + 1.0
        q[1] += top
        world = shapely.Polygon(obj.posed(q))
        drop = shapely.distance(world, obstacle)
        lowered = q - [0.0, drop, 0.0]
        if shapely.intersection(shapely.Polygon(obj.posed(lowered)), obstacle).area > 0.0:
            return  # the gap is not along y: no exact touching pose this way
        q = lowered
    overlap = shapely.intersection(shapely.Polygon(obj.posed(q)), obstacle).area
    depth = _world_depth(SHAPES[i], [SHAPES[j] * 1.3], q)
    if overlap > 1e-9:
        assert depth > 0.0
    elif overlap == 0.0:
        assert depth == 0.0


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(range(len(SHAPES))), st.floats(-math.pi, math.pi), st.floats(-0.5, 0.5))
def test_depth_never_shrinks_sinking_into_a_floor(i, theta, x):
    env, obj = Environment([Polygon.aabb(-20.0, -20.0, 20.0, 0.0)]), Polygon(SHAPES[i])
    lowest = obj.posed([0.0, 0.0, theta])[:, 1].min()
    depths = [env.penetration(obj, (x, -lowest - s, theta)) for s in np.linspace(-0.05, 1.0, 30)]
    assert np.all(np.diff(depths) >= -1e-12)
    assert depths[0] == 0.0 and depths[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("seed", [0, 2])
def test_t_part_pushed_around_a_pillar_plans_no_deep_pose(seed):
    # The task of issue 25, as a variant of our own: its solved plans verify, and no pose of them lies deeper
    # than PENETRATION by the brute-force reference.
    import cmg_ompl

    problem = cmg_ompl.load_problem(Path(__file__).parent / "data" / "t_part_pillar.toml")
    trajectory = cmg_ompl.plan(problem, seed=seed, time_limit=20, simplify=False).trajectory
    assert trajectory.solved
    assert cmg_ompl.verify(problem, trajectory).valid
    pieces = triangles(problem.obj.vertices)
    solids = [triangles(o.vertices) for o in problem.obstacles]
    for step in trajectory.steps:
        c, s = math.cos(step.q[2]), math.sin(step.q[2])
        world = pieces @ np.array([[c, s], [-s, c]]) + step.q[:2]
        assert max(minkowski_mtd(world, tb) for tb in solids) <= PENETRATION
