"""The independent plan checker (cmg_ompl.verify): hand-built valid plans pass, each mutation is caught by its check."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cmg_ompl import se2
from cmg_ompl.mechanics import Physics

from cmg_ompl.trajectory import EnvContact, FingerContact, Step, Trajectory
from cmg_ompl.equilibrium import balance_residual, load_wrench
from cmg_ompl.verifier import SUMMARY_LINES, verify
from cmg_ompl.verifier_motion import MIN_INTERPOLATION_SAMPLES, contact_velocities, infer_modes, interpolation_times
from conftest import load_benchmark

P1, P2, P6, P7 = (load_benchmark(name) for name in ("p1", "p2", "p6", "p7"))

RIGHT_SIDE = (0.5, 0.0), (-1.0, 0.0)      # P1 box: edge 1, inward normal -x
LEFT_SIDE = (-0.5, 0.0), (1.0, 0.0)       # P1 box: edge 3
TOP = (0.0, 0.5), (0.0, -1.0)             # P1 box: edge 2


def finger(index: int, placement) -> FingerContact:
    point, normal = placement
    return FingerContact(index, tuple(map(float, point)), tuple(map(float, normal)), (0.0, 0.0))


def plan(problem, poses, fingers, solved: bool = False) -> Trajectory:
    """A trajectory through poses; fingers is one tuple for every step or a list of one tuple per step."""
    per_step = fingers if isinstance(fingers, list) else [fingers] * len(poses)
    steps = tuple(Step(tuple(map(float, q)), tuple(f), ()) for q, f in zip(poses, per_step))
    return Trajectory(problem.name, solved, 0, 0.0, steps, len(steps), len(steps))


def push_poses(n: int = 10, dx: float = -0.1) -> list[tuple[float, float, float]]:
    """The P1 box sliding along the floor from its start in steps of dx."""
    return [(3.0 + dx * k, 0.5, 0.0) for k in range(n + 1)]


def codes(report) -> set[str]:
    return {f.check for f in report.failures}


def at(report, check: str) -> list[int]:
    return [f.step for f in report.failures if f.check == check]


# ---- valid plans ---------------------------------------------------------------------------------------------------

def test_push_along_the_floor_is_valid():
    # friction 0.3 * 10 = 3 on the floor, one finger pushing with f_n = 3 <= 6
    report = verify(P1, plan(P1, push_poses(), (finger(0, RIGHT_SIDE),)))
    assert report.valid, report.summary()
    assert report.failures == ()
    assert report.steps_checked == 11


def test_solved_push_ending_in_the_goal_is_valid():
    problem = replace(P1, goal=np.array([2.0, 0.5, 0.0]))
    report = verify(problem, plan(problem, push_poses(), (finger(0, RIGHT_SIDE),), solved=True))
    assert report.valid, report.summary()


def test_relocation_at_rest_then_push_is_valid():
    q0 = push_poses()[0]
    before = (finger(0, RIGHT_SIDE), finger(1, LEFT_SIDE))
    after = (finger(0, RIGHT_SIDE), finger(1, TOP))
    poses = [q0] + push_poses(5)
    report = verify(P1, plan(P1, poses, [before] + [after] * 6))
    assert report.valid, report.summary()


@given(dx=st.floats(0.01, 0.2), height=st.floats(-0.4, 0.4), n=st.integers(1, 4))
@settings(max_examples=25, deadline=None)
def test_any_push_from_the_right_is_valid_and_from_the_left_is_not(dx, height, n):
    # from the right: -f_n + 0.3 N = 0 needs f_n = 3 <= 6 and the floor's moment range covers the finger's
    poses = push_poses(n, -dx)
    right = verify(P1, plan(P1, poses, (finger(0, ((0.5, height), (-1.0, 0.0))),)))
    left = verify(P1, plan(P1, poses, (finger(0, ((-0.5, height), (1.0, 0.0))),)))
    assert right.valid, right.summary()
    assert at(left, "quasistatic") == list(range(n))


def test_depth_correction_lets_a_penetrating_contact_push_out_and_carry_force():
    start = (3.0, 0.495, 0.0)   # 0.005 into the floor, within PENETRATION
    problem = replace(P1, start=np.array(start))
    report = verify(problem, plan(problem, [start, (3.0, 0.5, 0.0)], ()))
    assert report.valid, report.summary()


def test_tabletop_push_through_the_centre_is_valid():
    poses = [(-2.0, -1.25 + 0.1 * k, 0.0) for k in range(5)]
    report = verify(P7, plan(P7, poses, (finger(0, ((0.0, -1.0), (0.0, 1.0))),)))
    assert report.valid, report.summary()


def test_tabletop_off_centre_push_turns_the_block_along_the_limit_surface():
    # a push (0, f) at p = (0.3, -1) is the wrench (0, f, 0.3 f); the table answers the twist A (0, 1, 0.3)
    physics = Physics.from_problem(P7)
    direction = np.array([0.0, 1.0 / physics.ls_force ** 2, 0.3 / physics.ls_moment ** 2])
    xi = 0.1 * direction / np.linalg.norm(direction)
    poses = [np.array([-2.0, -1.25, 0.0])]
    for _ in range(3):
        poses.append(se2.step(poses[-1], xi))
    report = verify(P7, plan(P7, poses, (finger(0, ((0.3, -1.0), (0.0, 1.0))),)))
    assert report.valid, report.summary()


def test_tabletop_relocation_always_holds():
    q0 = (-2.0, -1.25, 0.0)
    report = verify(P7, plan(P7, [q0, q0], [(finger(0, ((0.0, -1.0), (0.0, 1.0))),), ()]))
    assert report.valid, report.summary()


def test_the_recorded_contacts_are_ignored_and_a_json_round_trip_changes_nothing():
    trajectory = plan(P1, push_poses(3), (finger(0, LEFT_SIDE),))
    bogus = (EnvContact((0.0, 0.0), (0.0, 1.0), "separate", (0.0, 0.0)),)
    with_contacts = replace(trajectory, steps=tuple(replace(s, env_contacts=bogus) for s in trajectory.steps))
    reports = [verify(P1, t) for t in (trajectory, with_contacts, Trajectory.from_json(trajectory.to_json()))]
    assert [codes(r) for r in reports] == [{"quasistatic"}] * 3
    assert [at(r, "quasistatic") for r in reports] == [[0, 1, 2]] * 3
    assert "the plan lists 1 separate" in reports[1].failures[0].reason


# ---- mutated plans -------------------------------------------------------------------------------------------------

def test_plan_for_another_problem():
    report = verify(P1, replace(plan(P1, push_poses(2), (finger(0, RIGHT_SIDE),)), problem="other"))
    assert codes(report) == {"problem"}
    assert report.failures[0].step is None


def test_first_pose_off_the_start():
    poses = [(3.0 + 1e-3, 0.5, 0.0), (2.9, 0.5, 0.0)]
    report = verify(P1, plan(P1, poses, (finger(0, RIGHT_SIDE),)))
    assert codes(report) == {"start"}
    assert "off by 0.001" in report.failures[0].reason


def test_solved_plan_ending_outside_the_goal():
    report = verify(P1, plan(P1, push_poses(), (finger(0, RIGHT_SIDE),), solved=True))
    assert codes(report) == {"goal"}
    assert at(report, "goal") == [10]


def test_pose_shifted_into_the_floor():
    poses = push_poses()
    poses[5] = (poses[5][0], 0.45, 0.0)
    report = verify(P1, plan(P1, poses, (finger(0, RIGHT_SIDE),)))
    assert at(report, "penetration") == [5]
    assert "by 0.05" in next(f.reason for f in report.failures if f.check == "penetration")


def test_motion_that_cuts_through_a_corner_between_clear_poses():
    # the box's bottom-left vertex passes the floor's corner (4, 0) from (4.005, -0.1) to (3.885, 0.02)
    start, end = (4.505, 0.4, 0.0), (4.385, 0.52, 0.0)
    problem = replace(P1, start=np.array(start))
    report = verify(problem, plan(problem, [start, end], ()))
    assert at(report, "interpolation") == [0]
    assert "penetration" not in codes(report)


def test_teleport():
    poses = push_poses(4) + [(1.9, 0.5, 0.0)]
    report = verify(P1, plan(P1, poses, (finger(0, RIGHT_SIDE),)))
    assert codes(report) == {"jump"}
    assert at(report, "jump") == [4]


def test_box_pushed_down_into_the_floor():
    report = verify(P1, plan(P1, [(3.0, 0.5, 0.0), (3.0, 0.495, 0.0)], ()))
    assert codes(report) == {"penetrating-motion"}
    assert at(report, "penetrating-motion") == [0, 0]   # both floor corners


def test_box_rising_without_support():
    report = verify(P1, plan(P1, [(3.0, 0.5, 0.0), (3.0, 0.6, 0.0)], ()))
    assert codes(report) == {"quasistatic", "final-equilibrium"}
    assert "2 separate" in report.failures[0].reason


def test_lift_beyond_the_finger_force_limit():
    # pinching at (+-0.5, 0) holds at most 2 * 0.8 * f_max: 9.6 < 10 with P1's f_max = 6
    poses = [(3.0, 0.5 + 0.1 * k, 0.0) for k in range(3)]
    pinch = (finger(0, RIGHT_SIDE), finger(1, LEFT_SIDE))
    report = verify(P1, plan(P1, poses, pinch))
    assert codes(report) == {"quasistatic", "final-equilibrium"}
    assert at(report, "quasistatic") == [0, 1]
    assert at(report, "final-equilibrium") == [2]


@pytest.mark.parametrize("f_max, lifts", [(6.24, False), (6.26, True)])
def test_lift_is_judged_at_the_exact_force_limit(f_max, lifts):
    # 2 * 0.8 * 6.25 = 10: the weight
    problem = replace(P1, fingers=replace(P1.fingers, max_normal_force=f_max))
    poses = [(3.0, 0.5 + 0.1 * k, 0.0) for k in range(3)]
    report = verify(problem, plan(problem, poses, (finger(0, RIGHT_SIDE), finger(1, LEFT_SIDE))))
    assert report.valid is lifts


def test_finger_dragged_across_the_object_while_it_moves():
    moved = ((0.5, 0.1), (-1.0, 0.0))
    per_step = [(finger(0, RIGHT_SIDE),)] * 5 + [(finger(0, moved),)] * 6
    report = verify(P1, plan(P1, push_poses(), per_step))
    assert codes(report) == {"finger-moved"}
    assert at(report, "finger-moved") == [4]


def test_tabletop_push_that_needs_pulling():
    poses = [(-2.0, -1.25 + 0.1 * k, 0.0) for k in range(3)]
    report = verify(P7, plan(P7, poses, (finger(0, ((0.0, 1.0), (0.0, -1.0))),)))
    assert at(report, "quasistatic") == [0, 1]


def test_tabletop_push_needs_the_limit_surface_force():
    # pushing through the centre at any speed takes f_max = support_mu * weight = 5 from the finger: a limit 0.1 %
    # short of it fails
    poses = [(-2.0, -1.25 + 0.01 * k, 0.0) for k in range(3)]
    push = (finger(0, ((0.0, -1.0), (0.0, 1.0))),)
    weak = replace(P7, fingers=replace(P7.fingers, max_normal_force=4.995))
    strong = replace(P7, fingers=replace(P7.fingers, max_normal_force=5.005))
    assert at(verify(weak, plan(weak, poses, push)), "quasistatic") == [0, 1]
    assert verify(strong, plan(strong, poses, push)).valid


def test_tabletop_single_finger_cannot_spin_the_block_in_place():
    poses = [(-2.0, -1.25, 0.05 * k) for k in range(3)]
    report = verify(P7, plan(P7, poses, (finger(0, ((0.5, 0.5), (-1.0, 0.0))),)))
    assert at(report, "quasistatic") == [0, 1]


@pytest.mark.parametrize("released, holds", [(0, True), (1, False)])
def test_relocation_in_the_air_holds_only_with_the_finger_below(released, holds):
    # the blade held 0.8 above the table by fingers on top (0) and below (1); one of them is moved to (0.5, top)
    q = (0.0, 3.0, 0.0)
    problem = replace(P2, start=np.array(q))
    both = (finger(0, ((0.0, 0.2), (0.0, -1.0))), finger(1, ((0.0, -0.2), (0.0, 1.0))))
    after = tuple(f if f.finger != released else finger(released, ((0.5, 0.2), (0.0, -1.0))) for f in both)
    report = verify(problem, plan(problem, [q, q], [both, after]))
    assert report.valid is holds
    assert codes(report) == (set() if holds else {"relocation-equilibrium", "final-equilibrium"})


def test_finger_inside_the_object():
    report = verify(P1, plan(P1, push_poses(2), (finger(0, ((0.4, 0.0), (-1.0, 0.0))),)))
    assert codes(report) == {"finger-boundary"}
    assert at(report, "finger-boundary") == [0, 1, 2]


def test_finger_on_a_forbidden_edge_of_the_blade():
    report = verify(P2, plan(P2, [P2.start], (finger(0, ((1.0, 0.0), (-1.0, 0.0))),)))
    assert codes(report) == {"finger-edge"}


def test_finger_on_a_corner_of_a_forbidden_and_an_allowed_edge_needs_the_allowed_normal():
    corner = (1.0, 0.2)
    allowed = verify(P2, plan(P2, [P2.start], (finger(0, (corner, (0.0, -1.0))),)))
    forbidden = verify(P2, plan(P2, [P2.start], (finger(0, (corner, (-1.0, 0.0))),)))
    assert allowed.valid, allowed.summary()
    assert codes(forbidden) == {"finger-normal"}


def test_finger_with_the_wrong_normal():
    report = verify(P1, plan(P1, [P1.start], (finger(0, ((0.5, 0.0), (1.0, 0.0))),)))
    assert codes(report) == {"finger-normal"}


def test_finger_outside_its_workspace():
    # finger 0 owns the left half of the hand; the bar's right side is at world x = 0.5
    right, left = ((0.5, 0.25), (-1.0, 0.0)), ((-0.5, 0.25), (1.0, 0.0))
    report = verify(P6, plan(P6, [P6.start], (finger(0, right), finger(1, left))))
    assert codes(report) == {"finger-workspace"}
    assert at(report, "finger-workspace") == [0, 0]
    assert verify(P6, plan(P6, [P6.start], (finger(0, left), finger(1, right)))).valid


def test_finger_square_in_the_floor():
    report = verify(P1, plan(P1, [P1.start], (finger(0, ((0.0, -0.5), (0.0, 1.0))),)))
    assert codes(report) == {"finger-clearance"}


def test_finger_indices_out_of_range_or_twice():
    out = verify(P1, plan(P1, [P1.start], (finger(2, RIGHT_SIDE),)))
    twice = verify(P1, plan(P1, [P1.start], (finger(0, RIGHT_SIDE), finger(0, TOP))))
    assert codes(out) == {"finger-index"}
    assert codes(twice) == {"finger-index"}


def test_too_many_fingers():
    three = (finger(0, RIGHT_SIDE), finger(1, LEFT_SIDE), finger(2, TOP))
    report = verify(P1, plan(P1, [P1.start], three))
    assert codes(report) == {"finger-count", "finger-index"}


# ---- the pieces ----------------------------------------------------------------------------------------------------

def test_contact_velocities_and_modes_of_a_pivot():
    # a unit box turning about its bottom-left corner (-0.5, -0.5): that corner sticks, the other lifts off
    points = np.array([[-0.5, -0.5], [0.5, -0.5]])
    normals = np.array([[0.0, 1.0], [0.0, 1.0]])
    omega = 0.1
    xi = np.array([-omega * 0.5, omega * 0.5, omega])   # u(p) = v + omega (-p_y, p_x) = 0 at the pivot
    vn, vt = contact_velocities(points, normals, xi)
    np.testing.assert_allclose(vn, [0.0, 0.1], atol=1e-15)
    np.testing.assert_allclose(vt, [0.0, 0.0], atol=1e-15)
    assert infer_modes(vn, vt, np.zeros(2), 1e-6) == ("fixed", "separate")
    assert infer_modes(np.array([0.0, 0.0]), np.array([0.1, -0.1]), np.zeros(2), 1e-6) == ("right", "left")


def test_separation_is_judged_against_the_depth_correction():
    # vn = 0.005 only pushes a contact 0.005 deep back to touching: still a contact
    assert infer_modes(np.array([0.005]), np.array([0.0]), np.array([-0.005]), 1e-6) == ("fixed",)
    assert infer_modes(np.array([0.0051]), np.array([0.0]), np.array([-0.005]), 1e-6) == ("separate",)


def test_floor_holds_a_resting_box_and_nothing_holds_a_free_one():
    physics = Physics.from_problem(P1)
    floor_points, floor_normals = np.array([[-0.5, -0.5], [0.5, -0.5]]), np.array([[0.0, 1.0], [0.0, 1.0]])
    gravity = load_wrench(physics, 0.0, None)
    np.testing.assert_allclose(gravity, [0.0, 10.0, 0.0])
    assert balance_residual(physics, [], [], floor_points, floor_normals, ("fixed", "fixed"), gravity) < 1e-9
    assert balance_residual(physics, [], [], [], [], (), gravity) == pytest.approx(10.0)


def test_gravity_in_the_object_frame():
    physics = Physics.from_problem(P1)
    np.testing.assert_allclose(load_wrench(physics, math.pi / 2, None), [10.0, 0.0, 0.0], atol=1e-12)


def test_limit_surface_wrench():
    physics = Physics.from_problem(P7)
    np.testing.assert_allclose(load_wrench(physics, 0.3, np.array([0.0, 0.2, 0.0])), [0.0, physics.ls_force, 0.0])
    np.testing.assert_allclose(load_wrench(physics, 0.3, np.array([0.0, 0.0, -0.1])), [0.0, 0.0, -physics.ls_moment])
    xi = np.array([0.1, -0.05, 0.2])
    w = load_wrench(physics, 0.0, xi)
    a = np.diag([physics.ls_force ** -2, physics.ls_force ** -2, physics.ls_moment ** -2])
    assert w @ a @ w == pytest.approx(1.0)           # on the limit surface
    np.testing.assert_allclose(np.cross(a @ w, xi), 0.0, atol=1e-12)   # the twist is normal to it there
    np.testing.assert_allclose(load_wrench(physics, 0.0, None), 0.0)


def test_interpolation_sampling():
    assert len(interpolation_times(np.array([1e-4, 0.0, 0.0]))) == MIN_INTERPOLATION_SAMPLES
    times = interpolation_times(np.array([0.15, 0.0, 0.05]))    # eq. 8 length 0.2: 20 intervals
    np.testing.assert_allclose(times, np.arange(1, 20) / 20)


def test_summary_reads_well():
    assert verify(P1, plan(P1, push_poses(2), (finger(0, RIGHT_SIDE),))).summary() == (
        "p1_move_pivot: unsolved plan (path to the closest node), 3 steps checked: valid, but it stops short of the "
        "goal")
    report = verify(P1, plan(P1, push_poses(20), (finger(0, ((0.4, 0.0), (-1.0, 0.0))),), solved=True))
    lines = report.summary().splitlines()
    assert lines[0] == "p1_move_pivot: solved plan, 21 steps checked: INVALID, 22 failure(s)"
    assert lines[1] == "  by check: finger-boundary 21, goal 1"
    assert lines[2].startswith("  step 0: finger-boundary: finger 0 at (0.4, 0) is 0.1 from the nearest object edge")
    assert len(lines) == 2 + SUMMARY_LINES + 1
    assert lines[-1] == f"  ... and {22 - SUMMARY_LINES} more"
