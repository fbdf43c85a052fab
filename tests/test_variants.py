"""Task variants: the transforms keep what they should, and variants that cannot start or end are dropped."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl.loader import parse_problem
from cmg_ompl.variants import FAMILIES, heights, mirrored, object_scaled, serpentine, star, variants, world_scaled

ROOT = Path(__file__).resolve().parent.parent
TASKS = sorted((ROOT / "problems").glob("p*.toml")) + sorted((ROOT / "examples").glob("*.toml"))


def task(path: Path) -> dict:
    with path.open("rb") as handle:
        return tomllib.load(handle)


@pytest.mark.parametrize("path", TASKS, ids=[p.stem for p in TASKS])
def test_mirroring_twice_gives_the_task_back(path):
    original = task(path)
    assert mirrored(mirrored(original)) == original


def test_the_mirrored_blade_task_mirrors_poses_obstacles_and_forbidden_edges():
    p2 = task(ROOT / "problems" / "p2_pick_blade.toml")
    problem, image = parse_problem(p2, "p2"), parse_problem(mirrored(p2), "p2 mirrored")
    np.testing.assert_allclose(image.start, problem.start * [-1, 1, -1])
    np.testing.assert_allclose(image.goal, problem.goal * [-1, 1, -1])
    assert image.fingers.forbidden_edges == (1, 3)   # the blade's two ends, whichever side they are on
    for a, b in zip(problem.obstacles, image.obstacles):
        np.testing.assert_allclose(sorted(map(tuple, b.vertices * [-1, 1])), sorted(map(tuple, a.vertices)))


def test_scaling_the_world_scales_every_length_and_nothing_else():
    p1 = task(ROOT / "problems" / "p1_move_pivot.toml")
    problem, big = parse_problem(p1, "p1"), parse_problem(world_scaled(p1, 1.5), "p1 x1.5")
    np.testing.assert_allclose(big.obj.vertices, 1.5 * problem.obj.vertices)
    np.testing.assert_allclose(big.start, problem.start * [1.5, 1.5, 1])
    np.testing.assert_allclose(big.goal_tolerance, problem.goal_tolerance * [1.5, 1.5, 1])
    assert big.gravity == problem.gravity and big.fingers.max_normal_force == problem.fingers.max_normal_force


@pytest.mark.parametrize("scale", [0.7, 1.5])
def test_a_scaled_object_still_rests_on_the_floor(scale):
    p4 = task(ROOT / "problems" / "p4_cliff.toml")
    scaled = parse_problem(object_scaled(p4, scale), "p4")
    assert scaled.start[1] == pytest.approx(0.2 * scale)           # the block's bottom stays on the floor
    assert scaled.goal[1] == pytest.approx(7.0 + 0.2 * scale)      # and on the cliff top


def test_lower_obstacles_keep_the_object_on_them():
    p4 = task(ROOT / "problems" / "p4_cliff.toml")
    lower = parse_problem(heights(p4, 0.8), "p4 lower")
    assert lower.goal[1] == pytest.approx(0.8 * 7.0 + 0.2)   # still on top of the lowered cliff
    assert lower.start[1] == pytest.approx(0.2)               # still on the floor at y = 0


def test_variants_that_cannot_end_are_dropped_with_the_reason():
    p1 = task(ROOT / "problems" / "p1_move_pivot.toml")
    found = {v.name: v for v in variants(p1, "p1.toml")}
    big = found["p1_move_pivot [object x1.5]"]
    assert big.problem is None and "goal.q: the goal region holds no pose free of penetration" in big.reason
    assert found["p1_move_pivot [mirrored]"].problem is not None
    assert {v.family for v in found.values()} <= set(FAMILIES)


@pytest.mark.parametrize("name", ["p1_move_pivot", "p2_pick_blade", "p4_cliff"])
@pytest.mark.parametrize("family", ["mirrored", "world-scaled", "friction"])
def test_variants_of_the_problems_plan_to_plans_that_start_and_end_at_rest(name, family):
    from cmg_ompl import verify
    from cmg_ompl.api import plan

    variant = next(v for v in variants(task(ROOT / "problems" / f"{name}.toml"), name, (family,)) if v.problem)
    trajectory = plan(variant.problem, seed=0, time_limit=30.0).trajectory
    report = verify(variant.problem, trajectory)
    assert report.complete, report.summary()


def test_the_maze_and_star_builders_give_the_examples_back():
    maze, roll = task(ROOT / "examples" / "puck_maze.toml"), task(ROOT / "examples" / "star_roll.toml")
    rebuilt = serpentine(maze, 3, 0.8)
    assert [o["box"] for o in rebuilt["obstacles"]] == [o["box"] for o in maze["obstacles"]]
    assert (rebuilt["start"], rebuilt["goal"], rebuilt["bounds"]) == (maze["start"], maze["goal"], maze["bounds"])
    rolls = round(roll["goal"]["q"][0] / 0.5)
    assert star(roll, 6, rolls) == roll


@pytest.mark.parametrize("family, example", [("maze", "puck_maze"), ("rolling", "star_roll")])
def test_the_maze_and_rolling_families_vary_their_example_alone(family, example):
    found = [v for path in TASKS for v in variants(task(path), path.stem, (family,))]
    assert len(found) == 4 and all(v.name.startswith(f"{example} [") for v in found)
    assert all(v.problem is not None for v in found), [v.reason for v in found if v.problem is None]
