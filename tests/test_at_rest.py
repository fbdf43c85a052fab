"""Plans start and end at rest: the verifier's end checks, the planner's goal test, goals that say at_rest, and
tasks that cannot start or end."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl import verify
from cmg_ompl.api import plan
from cmg_ompl.equilibrium import held
from cmg_ompl.mechanics import Physics
from cmg_ompl.loader import load_problem, parse_problem
from cmg_ompl.trajectory import FingerContact, Step, Trajectory
from conftest import load_benchmark

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
L_FLIP = load_problem(EXAMPLES / "l_bracket_flip.toml")
NO_FINGERS = np.zeros((0, 2))


def steps_plan(problem, poses, fingers, solved=False) -> Trajectory:
    steps = tuple(Step(tuple(map(float, q)), fingers, ()) for q in poses)
    return Trajectory(problem.name, solved, 0, 0.0, steps, len(steps), len(steps))


def ledge_task(mirror: float = 1.0) -> dict:
    """A 1 x 1 box on a ledge ending at x = 0, a weak finger on its trailing side (mirror -1: the scene mirrored)."""
    ledge = sorted((0.0, -3.0 * mirror))
    return {"name": "ledge", "plane": "vertical", "object": {"box": [1.0, 1.0], "mu": 0.05},
            "fingers": {"count": 1, "mu": 0.8, "max_normal_force": 1.0},
            "obstacles": [{"box": [ledge[0], -1.0, ledge[1], 0.0]}, {"box": [-3.0, -3.0, 3.0, -2.0]}],
            "start": {"q": [-0.65 * mirror, 0.5, 0.0]}, "goal": {"q": [0.05 * mirror, 0.5, 0.0],
                                                                "tolerance": [0.2, 0.2, 0.2]},
            "bounds": {"x": [-3.0, 3.0], "y": [-2.0, 3.0]}}


@pytest.mark.parametrize("mirror", [1.0, -1.0], ids=["ledge", "mirrored"])
def test_a_push_off_the_ledge_ends_where_nothing_holds_the_box(mirror):
    # every push is quasistatic (the ledge supports the box at the start of each step), but the last one moves the
    # centre of mass 0.05 past the edge: a finger of at most 1 cannot hold a weight of 10 there
    problem = parse_problem(ledge_task(mirror), "ledge.toml")
    pusher = (FingerContact(0, (-0.5 * mirror, 0.0), (mirror, 0.0), (0.0, 0.0)),)
    poses = [(mirror * (-0.65 + 0.1 * k), 0.5, 0.0) for k in range(8)]
    report = verify(problem, steps_plan(problem, poses, pusher))
    assert {f.check for f in report.failures} == {"final-equilibrium"}, report.summary()
    assert [f.step for f in report.failures] == [7]
    shorter = verify(problem, steps_plan(problem, poses[:-1], pusher))
    assert shorter.valid and not shorter.complete, shorter.summary()


def test_a_grasp_that_is_only_a_couple_cannot_hold_the_blade():
    # two fingers on the blade's two broad faces at different points along it squeeze it into a couple
    p2 = load_benchmark("p2_pick_blade")
    physics = Physics.from_problem(p2)
    air = np.array([0.0, 3.0, 0.0])
    top, bottom = p2.obj.vertices[:, 1].max(), p2.obj.vertices[:, 1].min()
    couple = (np.array([[-0.6, top], [0.6, bottom]]), np.array([[0.0, -1.0], [0.0, 1.0]]))
    pinch = (np.array([[0.0, top], [0.0, bottom]]), np.array([[0.0, -1.0], [0.0, 1.0]]))
    assert not held(p2, physics, air, *couple)
    assert held(p2, physics, air, *pinch)


def test_start_equilibrium_is_checked_on_the_first_step():
    problem = parse_problem(ledge_task(), "ledge.toml")
    beyond = [(0.05, 0.5, 0.0)]
    report = verify(replace(problem, start=np.array(beyond[0])), steps_plan(problem, beyond, ()))
    assert {f.check for f in report.failures} == {"start-equilibrium", "final-equilibrium"}


def test_at_rest_fails_a_plan_that_ends_in_the_fingers():
    p6 = load_benchmark("p6_inhand_t")
    fingers = tuple(FingerContact(k, (x, y), tuple(map(float, p6.obj.inward_normals[edge])), (0.0, 0.0))
                    for k, (edge, x, y) in enumerate(p6.start_fingers))
    problem = replace(p6, goal=p6.start, goal_at_rest=True)
    held_plan = steps_plan(problem, [p6.start], fingers, solved=True)
    assert {f.check for f in verify(problem, held_plan).failures} == {"at-rest"}
    assert verify(replace(problem, goal_at_rest=False), held_plan).complete


def bracket_variants():
    """The L flip as written, mirrored left-right, scaled 1.5x, and with half the floor friction."""
    yield "as written", L_FLIP
    mirrored = L_FLIP.obj.vertices * np.array([-1.0, 1.0])
    yield "mirrored", replace(L_FLIP, obj=type(L_FLIP.obj)(mirrored), goal=L_FLIP.goal * np.array([1.0, 1.0, -1.0]))
    scaled = replace(L_FLIP, obj=type(L_FLIP.obj)(L_FLIP.obj.vertices * 1.5), start=L_FLIP.start * [1, 1.5, 1],
                     goal=L_FLIP.goal * [1, 1.5, 1])
    yield "scaled", scaled
    yield "low friction", replace(L_FLIP, mu=0.25)


@pytest.mark.parametrize("name, problem", list(bracket_variants()), ids=[n for n, _ in bracket_variants()])
def test_the_l_bracket_flip_ends_resting_on_the_floor(name, problem):
    physics = Physics.from_problem(problem)
    for seed in range(5):
        trajectory = plan(problem, seed=seed, time_limit=30).trajectory
        report = verify(problem, trajectory)
        assert report.complete, f"{name} seed {seed}: {report.summary()}"
        assert held(problem, physics, trajectory.steps[-1].q, NO_FINGERS, NO_FINGERS)


def test_without_at_rest_the_flip_may_end_in_the_fingers():
    # what at_rest is for: without it the planner may stop with the bracket tilted in its fingers
    free = replace(L_FLIP, goal_at_rest=False)
    physics = Physics.from_problem(free)
    ends = [plan(free, seed=seed, time_limit=30).trajectory.steps[-1].q for seed in range(3)]
    assert not any(held(free, physics, q, NO_FINGERS, NO_FINGERS) for q in ends)
    assert math.isclose(L_FLIP.goal[2], math.pi / 2, abs_tol=1e-4)
