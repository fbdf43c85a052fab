"""The quasistatic motion validator for OMPL's baseline planners.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from cmg_ompl.baseline import (NOT_QUASISTATIC, PENETRATING, QuasistaticMotionValidator, baseline_trajectory,
                               make_baseline_setup, motion_key, path_poses)
from cmg_ompl.setup import make_setup, pose_of, sample_goal_pose, sample_valid_goal_pose, set_pose, violation
from cmg_ompl.tolerances import PENETRATION
from cmg_ompl.verifier import verify

ROOT = Path(__file__).resolve().parent.parent
ON_FLOOR = (3.0, 0.5, 0.0)  # P1's start: the box resting on the floor


def validator_of(ss: og.SimpleSetup) -> QuasistaticMotionValidator:
    """The setup's motion validator, after a garbage collection: OMPL's shared_ptr alone keeps it alive."""
    gc.collect()
    validator = ss.getSpaceInformation().getMotionValidator()
    assert isinstance(validator, QuasistaticMotionValidator)
    return validator


def check_motion(ss: og.SimpleSetup, q1, q2) -> bool:
    """si.checkMotion between two poses, through OMPL."""
    si = ss.getSpaceInformation()
    s1, s2 = si.allocState(), si.allocState()
    set_pose(s1, q1)
    set_pose(s2, q2)
    return si.checkMotion(s1, s2)


def goal_samples(ss: og.SimpleSetup, count: int) -> list[np.ndarray]:
    """`count` poses from the setup goal's sampleGoal, each asserted valid by the setup's validity checker."""
    si = ss.getSpaceInformation()
    state = si.allocState()
    samples = []
    for _ in range(count):
        ss.getGoal().sampleGoal(state)
        assert si.isValid(state)
        samples.append(pose_of(state))
    return samples


def test_goal_samples_are_valid_in_the_goal_and_reproducible(p1):
    rng = np.random.default_rng(0)
    assert sum(violation(p1, sample_goal_pose(p1, rng)) > PENETRATION for _ in range(300)) > 100  # the raw draws
    first, second = goal_samples(make_setup(p1, seed=0), 300), goal_samples(make_setup(p1, seed=0), 300)
    assert all(p1.in_goal(q) for q in first)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, goal_samples(make_setup(p1, seed=1), 300))


def test_goal_sampler_takes_the_least_penetrating_draw_when_none_is_valid(p1):
    in_the_wall = dataclasses.replace(p1, goal=np.array([-0.5, 2.0, 0.0]))  # x is clipped to 0: half in the wall
    rng = np.random.default_rng(7)
    draws = [sample_goal_pose(in_the_wall, rng) for _ in range(5)]
    depths = [violation(in_the_wall, q) for q in draws]
    assert min(depths) > PENETRATION and len(set(depths)) == 5
    chosen = sample_valid_goal_pose(in_the_wall, np.random.default_rng(7), tries=5)
    np.testing.assert_array_equal(chosen, draws[int(np.argmin(depths))])


def test_two_weak_fingers_cannot_lift_the_box(p1):
    ss = make_baseline_setup(p1)
    validator = validator_of(ss)
    lifted = (3.0, 1.5, 0.0)
    assert validator.rejection(ON_FLOOR, lifted) == NOT_QUASISTATIC  # 2 fingers x 0.8 x 6 < weight 10
    assert not check_motion(ss, ON_FLOOR, lifted)
    assert (validator.valid_motions, validator.invalid_motions) == (0, 1)


def test_a_finger_can_push_the_box_along_the_floor(p1):
    ss = make_baseline_setup(p1)
    validator = validator_of(ss)
    pushed = (2.0, 0.5, 0.0)
    assert validator.rejection(ON_FLOOR, pushed) is None
    assert check_motion(ss, ON_FLOOR, pushed)
    assert (validator.valid_motions, validator.invalid_motions) == (1, 0)


def test_motions_through_the_wall_are_rejected(p1):
    validator = validator_of(make_baseline_setup(p1))
    assert validator.rejection((1.0, 0.5, 0.0), (0.2, 0.5, 0.0)) == PENETRATING  # ends 0.3 deep in the wall
    # Both poses touch the wall face without penetrating; turning in place swings a corner through it.
    assert validator.rejection((0.5, 2.0, 0.0), (0.5, 2.0, 0.5 * math.pi)) == PENETRATING


def test_motions_are_checked_at_the_resolution(p1):
    validator = validator_of(make_baseline_setup(p1))
    poses = validator.interpolated(ON_FLOOR, (1.0, 0.5, 0.0))
    assert len(poses) == 21
    assert all(abs(b[0] - a[0]) <= 0.1 + 1e-12 for a, b in zip(poses, poses[1:]))
    assert validator.rejection(ON_FLOOR, (2.0, 0.5, 0.0)) == validator.rejection(ON_FLOOR, (2.0, 0.5, 0.0))


def test_accepted_motions_remember_the_placement_that_carried_them(p1):
    ss = make_baseline_setup(p1)
    validator = validator_of(ss)
    pushed, lifted = (2.0, 0.5, 0.0), (3.0, 1.5, 0.0)
    assert check_motion(ss, ON_FLOOR, pushed) and not check_motion(ss, ON_FLOOR, lifted)
    assert list(validator.carriers) == [motion_key(ON_FLOOR, pushed)]
    fingers = validator.carriers[motion_key(ON_FLOOR, pushed)]
    assert [f.index for f in fingers] == list(range(p1.fingers.count))
    assert validator.carrier(ON_FLOOR, pushed) == fingers and validator.carrier(ON_FLOOR, lifted) is None
    assert validator.rejection(ON_FLOOR, pushed) is None
    assert (validator.valid_motions, validator.invalid_motions) == (1, 1)  # carrier and rejection do not count
    validator.reset()
    assert (validator.valid_motions, validator.invalid_motions, validator.carriers) == (0, 0, {})


def motion_starts(validator: QuasistaticMotionValidator, poses) -> list[int]:
    """Index in a baseline trajectory's steps of each motion's first step, and of the last step."""
    starts, k, previous = [], 0, None
    for q1, q2 in zip(poses, poses[1:]):
        fingers = validator.carrier(q1, q2)
        if starts and fingers != previous:
            k += 1  # the relocation step before this motion
        starts.append(k)
        k += len(validator.interpolated(q1, q2)) - 1
        previous = fingers
    return starts + [k]


def test_a_floor_push_becomes_a_trajectory_the_verifier_accepts(p1):
    validator = validator_of(make_baseline_setup(p1))
    poses = [np.array(q) for q in (ON_FLOOR, (2.5, 0.5, 0.0), (2.0, 0.5, 0.0), (1.75, 0.5, 0.0))]
    trajectory = baseline_trajectory(validator, poses, solved=False, tree_nodes=7)
    carriers = [validator.carrier(a, b) for a, b in zip(poses, poses[1:])]
    assert None not in carriers and len(set(carriers)) == 3
    assert len(trajectory.steps) == 5 + 5 + 3 + 2 + 1  # sub-steps <= 0.1, 2 relocations, the end
    assert (trajectory.path_nodes, trajectory.tree_nodes, trajectory.finger_relocations) == (4, 7, 2)
    starts = motion_starts(validator, poses)
    for q, k in zip(poses, starts):
        assert trajectory.steps[k].q == tuple(q)
    for fingers, first, end in zip(carriers, starts, starts[1:]):
        assert all(step.finger_key() == tuple((f.index, f.point, f.normal) for f in fingers)
                   for step in trajectory.steps[first:end])
    report = verify(p1, trajectory)  # the floor holds the box while the fingers relocate
    assert report.valid and report.steps_checked == len(trajectory.steps)


def test_a_motion_no_placement_carries_has_no_fingers_and_fails_verification(p1):
    validator = validator_of(make_baseline_setup(p1))
    trajectory = baseline_trajectory(validator, [np.array(ON_FLOOR), np.array((3.0, 0.7, 0.0))], solved=False)
    assert [s.q for s in trajectory.steps] == [ON_FLOOR, (3.0, 0.6, 0.0), (3.0, 0.7, 0.0)]
    assert all(s.fingers == () for s in trajectory.steps)
    report = verify(p1, trajectory)
    assert not report.valid and [(f.step, f.check) for f in report.failures] == [(0, "quasistatic"),
                                                                                (1, "quasistatic"),
                                                                                (2, "final-equilibrium")]


def test_an_rrt_plan_on_p1_becomes_a_trajectory_the_verifier_judges(p1):
    ss = make_baseline_setup(p1)
    si = ss.getSpaceInformation()
    rrt = og.RRT(si)
    rrt.setRange(0.2)
    ss.setPlanner(rrt)
    ss.solve(10.0)
    pdef = ss.getProblemDefinition()
    assert pdef.hasSolution()
    poses = path_poses(pdef.getSolutionPath())
    validator = validator_of(ss)
    assert all(motion_key(a, b) in validator.carriers for a, b in zip(poses, poses[1:]))  # RRT checked each
    trajectory = baseline_trajectory(validator, poses, solved=pdef.hasExactSolution())
    starts = motion_starts(validator, poses)
    assert [trajectory.steps[k].q for k in starts] == [tuple(q) for q in poses]
    relocations = {k - 1 for k in starts[1:-1] if trajectory.steps[k - 1].q == trajectory.steps[k].q}
    assert len(relocations) == trajectory.finger_relocations
    report = verify(p1, trajectory)
    assert report.solved == pdef.hasExactSolution() and report.steps_checked == len(trajectory.steps)
    assert {f.step for f in report.failures if f.check == "relocation-equilibrium"} <= relocations
    assert not any(f.check in ("start", "jump", "finger-moved", "finger-boundary") for f in report.failures)


def test_rrt_runs_on_the_p2_baseline_setup(p2):
    ss = make_baseline_setup(p2)
    ss.setPlanner(og.RRT(ss.getSpaceInformation()))
    status = ss.solve(0.5)
    assert status.getStatus() in (ob.PlannerStatus.EXACT_SOLUTION, ob.PlannerStatus.APPROXIMATE_SOLUTION,
                                  ob.PlannerStatus.TIMEOUT)
    validator = validator_of(ss)
    assert validator.valid_motions + validator.invalid_motions > 0


def test_table1_smoke_run_prints_the_table_and_writes_the_records(tmp_path):
    out = tmp_path / "runs.json"
    command = [sys.executable, "-m", "benchmarks.table1", "--problems", "p1", "--seeds", "0-1", "--rate-seeds", "0-2",
               "--time-limit", "5", "--jobs", "1", "--out", str(out)]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    assert "| p1_move_pivot | 2/2 | 10/10 |" in result.stdout
    assert "3/3 = 100 % (44-100 %) |" in result.stdout           # Wilson's 95 % interval for 3 of 3
    assert "one tree per run" in result.stdout
    records = json.loads(out.read_text())
    assert records["restarts"] is False
    assert [(r["task"], r["seed"], r["solved"], r["valid"], r["trees"]) for r in records["runs"]] == [
        ("p1_move_pivot", s, True, True, 1) for s in range(3)]