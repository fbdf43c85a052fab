"""The verifier's own geometry (cmg_ompl.verifier_geometry): penetration depth against a brute-force reference,
contacts against the planner's Environment on plan poses and on random poses near contact, finger clearance."""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

from cmg_ompl import verifier_geometry as vg
from cmg_ompl.polygons import Polygon
from cmg_ompl.loader import load_problem
from cmg_ompl.problem import Problem
from cmg_ompl.tolerances import FINGER_CLEARANCE, PENETRATION
from cmg_ompl.trajectory import FingerContact, Step, Trajectory
from cmg_ompl.verifier import verify
from conftest import PROBLEM_FILES, REPO

PLANS = Path(__file__).parent / "data" / "verifier_plans.json.gz"
"""Plans of problems/*.toml and examples/*.toml, {"seed 0": {stem: plan file text}, ...}: seeds 0, 1 and 2, and
seed 0 with --no-simplify, made by `cmg-ompl plan FILE --seed N --out PLAN.json` at commit 2ff73f0."""

T_PART = [(-0.15, -0.73), (0.15, -0.73), (0.15, 0.07), (0.6, 0.07), (0.6, 0.37), (-0.6, 0.37), (-0.6, 0.07),
          (-0.15, 0.07)]
PILLAR = (2.6, 1.2, 3.4, 2.8)
HOOK = [(-0.5, 0.0), (0.5, 0.0), (0.5, -0.4), (0.4, -0.4), (0.4, -0.1), (-0.5, -0.1)]  # a lip hanging at +x
U_CUP = [(-0.6, -1.0), (0.6, -1.0), (0.6, 0.0), (0.3, 0.0), (0.3, -0.6), (-0.3, -0.6), (-0.3, 0.0), (-0.6, 0.0)]
T_SHAPE = [(-0.5, 0.0), (-0.5, 0.5), (0.5, 0.5), (0.5, 0.0), (0.25, 0.0), (0.25, -0.5), (-0.25, -0.5), (-0.25, 0.0)]


@pytest.fixture(scope="module")
def problems() -> dict[str, Problem]:
    files = list(PROBLEM_FILES) + sorted((REPO / "examples").glob("*.toml"))
    return {path.stem: load_problem(path) for path in files}


def scene(base: Problem, obj, obstacles) -> Problem:
    """The base problem with another object and other obstacles (nothing else of it is used here)."""
    return replace(base, obj=Polygon(np.array(obj, dtype=float)),
                   obstacles=tuple(Polygon(np.array(o, dtype=float)) for o in obstacles))


def box(xmin: float, ymin: float, xmax: float, ymax: float) -> list[tuple[float, float]]:
    return [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]


def posed(problem: Problem, q) -> np.ndarray:
    c, s = math.cos(q[2]), math.sin(q[2])
    return np.asarray(problem.obj.vertices) @ np.array([[c, s], [-s, c]]) + np.asarray(q[:2])


# ---- the brute-force penetration reference -------------------------------------------------------------------------
AREA_EPS = 1e-18
"""A translated object overlaps an obstacle when their intersection has more area than this. A sliver between edges
crossing at angle phi, e deep, has area ~ e^2 / (2 phi): this resolves e ~ 1e-9 (shapely's area of the intersection
of touching polygons is 0 here)."""


def overlapping(vertices: np.ndarray, obstacle: shapely.Polygon, shifts: np.ndarray) -> np.ndarray:
    """Per translation (k, 2): does the polygon moved by it overlap the obstacle (intersection area > AREA_EPS)?"""
    moved = shapely.polygons(vertices[None, :, :] + shifts[:, None, :])
    return shapely.area(shapely.intersection(moved, obstacle)) > AREA_EPS


def first_exits(vertices: np.ndarray, obstacle: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Per direction u, the first distance along it (to 1e-9 of the reach) at which the moved polygon no longer
    overlaps the obstacle: a march of 12 steps up to the shift that takes the bounding boxes apart (free for sure),
    then bisection of the first free step."""
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    ahead = np.where(directions > 0.0, obstacle.max(axis=0) - vertices.min(axis=0),
                     vertices.max(axis=0) - obstacle.min(axis=0))
    with np.errstate(divide="ignore"):
        reach = (ahead / np.abs(directions)).min(axis=1)
    shape = shapely.Polygon(obstacle)
    fractions = np.linspace(0.0, 1.0, 13)[1:]
    free = np.array([~overlapping(vertices, shape, (f * reach)[:, None] * directions) for f in fractions]).T
    first = free.argmax(axis=1)  # the last fraction, 1, is always free
    low = np.where(first > 0, fractions[np.maximum(first - 1, 0)], 0.0) * reach
    high = fractions[first] * reach
    for _ in range(32):
        middle = (low + high) / 2.0
        inside = overlapping(vertices, shape, middle[:, None] * directions)
        low, high = np.where(inside, middle, low), np.where(inside, high, middle)
    return high


def reference_depth(problem: Problem, q) -> float:
    """The MTD by brute force: per obstacle, the shortest first exit over rays, 180 around the circle, then three
    times 40 rays about the best so far, each sweep 1/25 as wide as the last; the largest over obstacles."""
    vertices = posed(problem, q)
    depth = 0.0
    for obstacle in problem.obstacles:
        if not overlapping(vertices, shapely.Polygon(obstacle.vertices), np.zeros((1, 2)))[0]:
            continue
        angles = np.linspace(-math.pi, math.pi, 180, endpoint=False)
        exits = first_exits(vertices, np.asarray(obstacle.vertices), angles)
        width = 2.0 * math.pi / 180
        for _ in range(3):
            best, shortest = angles[int(np.argmin(exits))], float(exits.min())
            angles = best + np.linspace(-width, width, 40)
            exits = np.append(first_exits(vertices, np.asarray(obstacle.vertices), angles), shortest)
            angles = np.append(angles, best)
            width /= 25.0
        depth = max(depth, float(exits.min()))
    return depth


def free_on_the_circle(problem: Problem, q, radius: float) -> bool:
    """For every obstacle the object overlaps, some of 1800 translations of length radius, evenly around the
    circle, frees the object from it: no obstacle's MTD is much beyond radius (the depth is not underestimated)."""
    angles = np.linspace(-math.pi, math.pi, 1800, endpoint=False)
    shifts = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    vertices = posed(problem, q)
    shapes = [shapely.Polygon(o.vertices) for o in problem.obstacles]
    return all(not overlapping(vertices, shape, shifts).all() for shape in shapes
               if overlapping(vertices, shape, np.zeros((1, 2)))[0])


def shorter_translations_overlap(problem: Problem, q, depth: float) -> bool:
    """Some obstacle stays overlapped by the object under each of 1000 random translations shorter than
    depth - 1e-9 and 360 of exactly that length: the MTD is not overestimated."""
    rng = np.random.default_rng(0)
    radius = max(depth - 1e-9, 0.0)
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, 1000), np.linspace(-math.pi, math.pi, 360)])
    radii = radius * np.concatenate([np.sqrt(rng.uniform(size=1000)), np.ones(360)])
    shifts = radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    vertices = posed(problem, q)
    return any(overlapping(vertices, shapely.Polygon(obstacle.vertices), shifts).all()
               for obstacle in problem.obstacles)


def hard_poses(base: Problem) -> list[tuple[str, Problem, tuple[float, float, float]]]:
    """Poses where depth is easy to get wrong: edges crossing at a shallow angle by a corner (the T-part at the
    pillar of issue 25), a thin obstacle through the object with no vertex inside either, a non-convex hook caught
    on a corner, a T in a cup, a box sunk into a floor."""
    rng = np.random.default_rng(3)
    pillar = scene(base, T_PART, [box(*PILLAR)])
    poses = [("T-part at the pillar", pillar, (2.6710, 1.0522, 1.6120))]
    for _ in range(3):  # the T's top edge a few hundredths of a radian off the pillar's bottom face, corner inside
        tilt = rng.uniform(0.01, 0.08)
        corner = np.array([PILLAR[0] + rng.uniform(0.005, 0.03), PILLAR[1] + rng.uniform(0.0, 0.01)])
        c, s = math.cos(math.pi / 2 + tilt), math.sin(math.pi / 2 + tilt)
        local = np.array(T_PART[4])  # (0.6, 0.37): with theta ~ pi/2 the top edge runs along -y... faces the pillar
        q = corner - np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
        poses.append(("T-part corner crossing", pillar, (q[0], q[1], math.pi / 2 + tilt)))
    plate = scene(base, box(-0.5, -0.5, 0.5, 0.5), [box(-0.002, -2.0, 0.002, 2.0)])
    for _ in range(3):
        poses.append(("thin plate through the box", plate, (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
                                                            rng.uniform(-0.6, 0.6))))
    ledge = scene(base, HOOK, [box(-2.0, -2.0, 0.0, -0.05)])
    for _ in range(3):  # the hook's lip wrapped around the ledge's corner at the origin
        poses.append(("hook on a corner", ledge, (rng.uniform(-0.47, -0.38), rng.uniform(-0.06, -0.02),
                                                  rng.uniform(-0.05, 0.05))))
    cup = scene(base, T_SHAPE, [U_CUP])
    for _ in range(3):
        poses.append(("T in a cup", cup, (rng.uniform(-0.1, 0.1), rng.uniform(-0.15, 0.05), rng.uniform(-0.3, 0.3))))
    floor = scene(base, box(-0.5, -0.5, 0.5, 0.5), [box(-5.0, -1.0, 5.0, 0.0)])
    poses.append(("box sunk into a floor", floor, (0.3, 0.5 - 0.0073, 0.0)))
    return poses


def test_penetration_matches_the_brute_force_reference(problems):
    worst = 0.0
    depths = []
    for label, problem, q in hard_poses(problems["p7_planar_passage"]):
        depth, reference = vg.penetration(problem, q), reference_depth(problem, q)
        assert depth <= reference + 1e-9, (label, q, depth, reference)  # the reference's translation frees it
        assert shorter_translations_overlap(problem, q, depth), (label, q, depth)
        worst = max(worst, abs(depth - reference))
        depths.append(depth)
    assert worst < 3e-6, worst  # measured: 1.3e-6 (a hook: the free translations near the MTD's are a thin wedge)
    assert np.count_nonzero(np.array(depths) > PENETRATION) >= 6


def test_penetration_is_tight_on_plan_poses_pushed_deeper(problems):
    """On poses of plan steps pushed 0.004 down (into floors) or left (into walls), a translation 1e-7 longer than
    the depth frees the object and none shorter does."""
    checked = 0
    for name, trajectory in plan_trajectories().items():  # the stored plans' tasks
        problem = problems[name]
        for step in trajectory.steps[::10]:
            for push in ((0.0, -0.004), (-0.004, 0.0)):
                q = (step.q[0] + push[0], step.q[1] + push[1], step.q[2])
                depth = vg.penetration(problem, q)
                if depth > 1e-6:  # the area test resolves an overlap ~1e-9 deep
                    assert free_on_the_circle(problem, q, depth + 1e-7), (name, q, depth)
                    assert shorter_translations_overlap(problem, q, depth), (name, q, depth)
                    checked += 1
    assert checked > 20


def test_t_part_at_the_pillar_is_three_times_too_deep(problems):
    """Issue 25's pose: one vertex 0.0058 inside the pillar, a point of the T 0.031 inside; freeing it takes 0.032."""
    pillar = scene(problems["p7_planar_passage"], T_PART, [box(*PILLAR)])
    assert vg.penetration(pillar, (2.6710, 1.0522, 1.6120)) == pytest.approx(0.03214, abs=1e-5)


@pytest.mark.parametrize("q, depth", [((0.0, 0.5, 0.0), 0.0), ((0.0, 0.7, 0.3), 0.0), ((0.0, 0.4937, 0.0), 0.0063),
                                      ((0.0, 0.5 + 1e-12, 0.0), 0.0), ((-5.5, 0.499, 0.0), 0.0)])
def test_depth_of_a_box_on_a_floor(problems, q, depth):
    floor = scene(problems["p1_move_pivot"], box(-0.5, -0.5, 0.5, 0.5), [box(-5.0, -1.0, 5.0, 0.0)])
    assert vg.penetration(floor, q) == pytest.approx(depth, abs=1e-12)


def test_depth_is_zero_touching_and_positive_overlapping(problems):
    """Interiors disjoint: 0, a flush corner or a face on a face included; the slightest overlap counts."""
    floor = scene(problems["p1_move_pivot"], box(-0.5, -0.5, 0.5, 0.5),
                  [box(-5.0, -1.0, 5.0, 0.0), box(0.5, 0.0, 2.0, 1.0)])
    assert vg.penetration(floor, (0.0, 0.5, 0.0)) == 0.0
    assert vg.penetration(floor, (0.0, 0.5 - 1e-7, 0.0)) == pytest.approx(1e-7, rel=1e-6)
    assert vg.penetration(floor, (0.0 + 1e-7, 0.5, 0.0)) == pytest.approx(1e-7, rel=1e-6)


# ---- contacts --------------------------------------------------------------------------------------------------
def plan_trajectories() -> dict[str, Trajectory]:
    with gzip.open(PLANS, "rt") as stream:
        texts = json.load(stream)
    return {name: Trajectory.from_json(text, name) for name, text in texts["seed 0"].items()}


def all_plan_steps() -> list[tuple[str, Step]]:
    with gzip.open(PLANS, "rt") as stream:
        texts = json.load(stream)
    return [(name, step) for kind in texts.values() for name, text in kind.items()
            for step in Trajectory.from_json(text, name).steps]


def table(points, normals) -> np.ndarray:
    return np.column_stack([points, normals]).reshape(-1, 4)


def unmatched(ours: np.ndarray, theirs: np.ndarray, tol: float = 1e-7) -> tuple[list[int], list[int]]:
    """Rows of each table with no partner (every coordinate within tol) left in the other, matched one to one."""
    free = list(range(len(theirs)))
    lonely = []
    for i, row in enumerate(ours):
        partner = next((j for j in free if np.abs(theirs[j] - row).max() < tol), None)
        if partner is None:
            lonely.append(i)
        else:
            free.remove(partner)
    return lonely, free


def assert_agrees(problem: Problem, q, label) -> None:
    """Our contacts and Environment.contacts agree as sets of (point, normal), one to one, with the same
    distances."""
    q = np.asarray(q, dtype=float)
    ours = vg.contacts(problem, q)
    theirs = problem.environment.contacts(problem.obj, q).in_object_frame(q)
    our_rows = np.column_stack([table(ours.points, ours.normals), ours.distances])
    their_rows = np.column_stack([table(theirs.points, theirs.normals), np.array(theirs.gaps).reshape(-1)])
    lonely_ours, lonely_theirs = unmatched(our_rows, their_rows)
    assert not lonely_ours and not lonely_theirs, (label, q.tolist(), our_rows.tolist(), their_rows.tolist())


def test_contacts_agree_with_the_planner_on_every_plan_step(problems):
    steps = all_plan_steps()
    for k, (name, step) in enumerate(steps):
        assert_agrees(problems[name], step.q, (name, k))
    assert len(steps) > 1500


def near_contact_pose(rng: np.random.Generator, problem: Problem) -> np.ndarray:
    """A random pose pushed onto a contact: at a random or a flush angle, either a random object vertex put on (or
    within 1e-10 or 0.01 of) a random obstacle vertex, or a random position moved along the shortest line to the
    nearest obstacle until the gap is 0, +-1e-10 or uniform in [-0.01, 0.016]."""
    theta = rng.choice([rng.uniform(-math.pi, math.pi), rng.integers(-2, 3) * math.pi / 2,
                        rng.integers(-2, 3) * math.pi / 2 + rng.normal(0.0, 0.05)])
    c, s = math.cos(theta), math.sin(theta)
    if rng.uniform() < 0.3:
        obstacle = problem.obstacles[rng.integers(len(problem.obstacles))]
        w = obstacle.vertices[rng.integers(len(obstacle.vertices))]
        v = problem.obj.vertices[rng.integers(len(problem.obj.vertices))]
        t = w - np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]]) + rng.choice([0.0, 1e-10, 0.01]) * rng.normal(
            size=2)
        return np.array([t[0], t[1], theta])
    bounds = problem.bounds
    q = np.array([rng.uniform(*bounds[0]), rng.uniform(*bounds[1]), theta])
    shape = shapely.Polygon(posed(problem, q))
    obstacles = np.array([shapely.Polygon(o.vertices) for o in problem.obstacles])
    gaps = shapely.distance(shape, obstacles)
    nearest = int(np.argmin(gaps))
    if gaps[nearest] == 0.0:
        return near_contact_pose(rng, problem)
    start, end = np.array(shapely.shortest_line(shape, obstacles[nearest]).coords)
    gap = rng.choice([0.0, 0.0, 1e-10, -1e-10, rng.uniform(-0.01, 0.016)])
    q[:2] += (end - start) / gaps[nearest] * (gaps[nearest] - gap)
    return q


def test_contacts_agree_with_the_planner_near_contact(problems):
    rng = np.random.default_rng(7)
    base = problems["p6_inhand_t"]
    scenes = dict(problems)
    scenes["T in a cup"] = scene(base, T_SHAPE, [U_CUP, box(-2.0, -2.5, 2.0, -1.2)])
    scenes["cup around a T"] = scene(base, U_CUP, [T_SHAPE])
    scenes["T-part and pillar"] = replace(scene(base, T_PART, [box(*PILLAR), box(0.0, 0.0, 6.0, 0.5)]),
                                          bounds=np.array([[1.5, 4.5], [0.3, 3.5], [-math.pi, math.pi]]))
    touching = 0
    for name, problem in scenes.items():
        for trial in range(170):
            q = near_contact_pose(rng, problem)
            assert_agrees(problem, q, (name, trial))
            touching += len(vg.contacts(problem, q)) > 0
    assert touching > 0.9 * 170 * len(scenes)


def test_a_corner_past_a_buried_edge_touches_only_what_holds_it(problems):
    """The box's corner just past the side of a block that stands against a wall is inside the wall only: it
    touches the wall's face, not the block's top face, which ends at the wall (P7 seed 0, steps 53 and 54)."""
    problem = scene(problems["p7_planar_passage"], box(-0.5, -0.5, 0.5, 0.5),
                    [box(-1.0, -2.5, 3.0, 0.0), box(3.0, -2.5, 4.5, 4.0)])
    contacts = vg.contacts(problem, (3.0038 - 0.5, 0.5 - 5e-5, 0.0))
    corner = np.all(np.abs(contacts.points - (0.5, -0.5)) < 1e-12, axis=1)
    np.testing.assert_allclose(contacts.normals[corner], [[-1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(contacts.distances[corner], [-0.0038], atol=1e-12)


@pytest.mark.parametrize("q, expected", [
    ((0.5, 0.5, 0.0), [((0.5, -0.5), (0.0, 1.0), 0.0), ((-0.5, -0.5), (0.0, 1.0), 0.0)]),  # flush corner: once
    ((-0.5, 0.503, 0.0), [((0.5, -0.5), (0.0, 1.0), 0.003), ((0.5, -0.503), (0.0, 1.0), 0.003)]),  # both ends
    ((2.0, math.sqrt(0.5) + 0.02, math.pi / 4), []),
])
def test_contact_rules_on_a_floor(problems, q, expected):
    floor = scene(problems["p1_move_pivot"], box(-0.5, -0.5, 0.5, 0.5), [box(0.0, -1.0, 5.0, 0.0)])
    contacts = vg.contacts(floor, q)
    wanted = np.array([[*p, *n, d] for p, n, d in expected]).reshape(-1, 5)
    got = np.column_stack([contacts.points, contacts.normals, contacts.distances])
    assert sorted(np.round(got, 9).tolist()) == sorted(np.round(wanted, 9).tolist())


def test_corners_tip_to_tip_and_apart(problems):
    """Two convex corners on one point give the two extreme normals; 0.005 apart, one contact along their gap."""
    problem = scene(problems["p1_move_pivot"], box(-0.5, -0.5, 0.5, 0.5), [box(-1.0, -1.0, 0.0, 0.0)])
    tip = vg.contacts(problem, (0.5, 0.5, 0.0))
    assert sorted(np.round(tip.normals, 12).tolist()) == [[0.0, 1.0], [1.0, 0.0]]
    np.testing.assert_allclose(tip.points, [[-0.5, -0.5]] * 2)
    gap = 0.005 / math.sqrt(2.0)
    apart = vg.contacts(problem, (0.5 + gap, 0.5 + gap, 0.0))
    np.testing.assert_allclose(apart.normals, [[math.sqrt(0.5), math.sqrt(0.5)]], atol=1e-12)
    np.testing.assert_allclose(apart.distances, [0.005], atol=1e-12)


# ---- finger clearance ------------------------------------------------------------------------------------------
def test_square_clear_agrees_with_the_planner(problems):
    rng = np.random.default_rng(5)
    for name, problem in problems.items():
        corners = np.concatenate([o.vertices for o in problem.obstacles])
        for size in (0.0, 0.15, 0.2):
            centres = corners[rng.integers(len(corners), size=300)] + rng.uniform(-0.3, 0.3, (300, 2))
            centres[:20] = corners[rng.integers(len(corners), size=20)] + rng.choice([-1, 1], (20, 2)) * (
                size / 2.0 + FINGER_CLEARANCE + rng.choice([-1e-6, 1e-6], (20, 1)))
            assert vg.square_clear(problem, centres, size) == problem.environment.square_clear(centres, size), name


# ---- the verifier uses it ----------------------------------------------------------------------------------------
def test_the_verifier_catches_the_t_part_crossing_the_pillar(problems):
    """Issue 25: a pose whose one vertex lies 0.0058 inside the pillar, but the T's MTD is 0.032."""
    problem = scene(problems["p7_planar_passage"], T_PART, [box(*PILLAR)])
    q = (2.6710, 1.0522, 1.6120)
    finger = FingerContact(0, (0.0, -0.73), (0.0, 1.0), (0.0, 0.0))
    trajectory = Trajectory(problem.name, False, 0, 0.0, (Step(q, (finger,), ()),), 1, 1)
    problem = replace(problem, start=np.array(q))
    report = verify(problem, trajectory)
    assert [f.check for f in report.failures] == ["penetration"], report.summary()
    assert "by 0.03214" in report.failures[0].reason
