"""Projected forward integration (cmg_ompl.integrate): the paper's Fig. 2 example and small floor-block cases.

The Fig. 2 reference (docs/original_code.md §3.4) was made by the original's Euler integrator with the steered v* = R^T
(q_rand - q) (docs/original_code.md §2.4); ours steers with the SE(2) logarithm and moves by the exponential map, so the
points differ. Where they do, the tests compare what the contact mode fixes regardless of the integrator (the pivot
stays on the table, the height y as a function of theta, where the motion ends) and each tolerance says why it is what
it is.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from cmg_ompl import api, se2, variants
from cmg_ompl import verifier_geometry as vg
from cmg_ompl.contact_models import PointFinger
from cmg_ompl.extender import Extender, node_modes, turn_targets
from cmg_ompl.fingers import Finger, FingerSampler, fingers_ok
from cmg_ompl.contacts import Contacts
from cmg_ompl.integrate import (RememberingWorld, Stepping, Stop, World, _clear_inside, forward_integrate,
                                match_contacts, with_fingers)
from cmg_ompl.mechanics import Physics
from cmg_ompl.settings import Settings
from cmg_ompl.tree import Node

from cmg_ompl.tolerances import CONTACT_DISTANCE, PENETRATION, PENETRATION_INTERPOLATED
from cmg_ompl.verifier import interpolation_times
from cmg_ompl.loader import load_problem, parse_problem
from conftest import REPO, load_benchmark


# docs/original_code.md §3.4, goal 1 (the two points appended by hand are left out) and goal 2: (x, y, theta).
FIG2_GOAL1 = np.array([
    (-2.3, 2.2, 0), (-2.3127, 2.2998, -0.0998), (-2.3153, 2.3942, -0.1978), (-2.3087, 2.4825, -0.2933),
    (-2.2941, 2.564, -0.3861), (-2.2725, 2.6382, -0.4758), (-2.245, 2.7047, -0.5622), (-2.2129, 2.7636, -0.6452),
    (-2.1771, 2.815, -0.7245), (-2.1386, 2.8591, -0.8001), (-2.0982, 2.8964, -0.8718), (-2.0565, 2.9275, -0.9397),
    (-2.0143, 2.9528, -1.0037), (-1.9719, 2.973, -1.0638), (-1.93, 2.9888, -1.1201), (-1.8887, 3.0007, -1.1729),
    (-1.8483, 3.0094, -1.2221), (-1.8091, 3.0152, -1.268), (-1.7713, 3.0187, -1.3108), (-1.7348, 3.0203, -1.3507),
    (-1.6999, 3.0204, -1.3878), (-1.6666, 3.0192, -1.4223), (-1.6348, 3.017, -1.4545), (-1.6046, 3.014, -1.4845),
    (-1.5761, 3.0103, -1.5127), (-1.5494, 3.0062, -1.5391)])
FIG2_GOAL2 = np.array([
    (-2.3, 2.2, 0), (-2.3773, 2.3297, -0.1297), (-2.4371, 2.4599, -0.2667), (-2.4768, 2.5862, -0.4089),
    (-2.4951, 2.7015, -0.5526), (-2.4931, 2.7984, -0.6909), (-2.4758, 2.8705, -0.814), (-2.4514, 2.9175, -0.9122),
    (-2.4277, 2.9453, -0.9827), (-2.4085, 2.9615, -1.0303), (-2.3841, 2.9773, -1.083), (-2.3719, 2.9838, -1.1067)])

BLADE_PIVOT = (1.0, -0.2)       # the blade's bottom-right corner (object frame)
BLADE_TOP_RIGHT = (1.0, 0.2)
BLADE_SHORT_EDGE = 0.4
TABLE_TOP = 2.0
RIGHT_FACE, LEFT_FACE = (-1.0, 0.0), (1.0, 0.0)  # inward normals of a box's right (edge 1) and left (edge 3) faces


def world_of(problem, physics=None) -> World:
    return World(problem.obj, problem.environment, physics or Physics.from_problem(problem), problem)


def modes_by_x(contacts, *modes_left_to_right) -> tuple[str, ...]:
    """One mode per contact, in the contacts' own order, given left to right by the contacts' world x."""
    order = np.argsort(contacts.points[:, 0])
    assert len(order) == len(modes_left_to_right)
    modes = [""] * len(order)
    for rank, index in enumerate(order):
        modes[index] = modes_left_to_right[rank]
    return tuple(modes)


def world_point(q, point) -> np.ndarray:
    return se2.to_world_arrays(q, [point])[0]


# ---------------------------------------------------------------------------------------------------------------
# Fig. 2 (docs/original_code.md §3.4): the blade overhanging the table edge, pinched by two fingers, pivots about its
# bottom-right corner while that corner slides left, and the table-edge contact separates.
# ---------------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fig2():
    problem = load_benchmark("p2_pick_blade")
    # The Fig. 2 run had no finger force limit (docs/original_code.md §3.4: f_max None). P2's forbidden edges do not
    # matter: the fingers are given.
    physics = Physics.from_problem(problem)
    world = world_of(problem, dataclasses.replace(physics, finger=PointFinger(physics.finger.mu, math.inf)))
    q = np.array([-2.3, 2.2, 0.0])
    fingers = (Finger(0, 2, (-0.8, 0.2), (0.0, -1.0)), Finger(1, 0, (-0.8, -0.2), (0.0, 1.0)))
    return world, q, fingers


def fig2_run(fig2, q_target):
    world, q, fingers = fig2
    contacts = world.contacts(q)
    # The table's corner (-3, 2) under the blade's bottom face and the blade's bottom-right corner on the table top.
    order = np.argsort(contacts.points[:, 0])
    np.testing.assert_allclose(contacts.points[order], [(-3.0, 2.0), (-1.3, 2.0)], atol=1e-9)
    np.testing.assert_allclose(contacts.normals, [(0.0, 1.0), (0.0, 1.0)], atol=1e-9)
    return forward_integrate(world, q, q_target, fingers, contacts, modes_by_x(contacts, "separate", "left"))


def check_pivot_on_table(world, segment):
    """The pivot corner stays on the table top and slides left (never right) along the whole path.

    The exponential map moves a constant twist along a circle, so a sliding point rises by about
    (slide per step) * (turn per step) / 2 per step before the next step's depth correction (a.v = -d) pulls it
    back: here at most ~0.013 (< CONTACT_DISTANCE, else the contact would be lost); it never sinks deeper than
    PENETRATION. 'left' is a velocity constraint: the corner's velocity along the table is <= 0 at the start of
    every step (to the QP's accuracy); over the step the circle adds at most |omega| |v_corner| / 2 along it.
    The blade turns the negative way, toward the target angle, until the manifold's closest point, which the
    step that projects the whole remaining twist (a linearisation) may overshoot by a second-order amount that
    the next step takes back.
    """
    pivot = np.array([world_point(q, BLADE_PIVOT) for q in segment.poses])
    assert np.all(pivot[:, 1] >= TABLE_TOP - PENETRATION)
    assert np.all(pivot[:, 1] <= TABLE_TOP + CONTACT_DISTANCE)
    for q, solution, start, end in zip(segment.poses, segment.solutions, pivot, pivot[1:]):
        omega = solution.v[2]
        velocity = se2.world_velocity(q, solution.v)[:2] + omega * np.array([q[1] - start[1], start[0] - q[0]])
        assert velocity[0] <= 1e-9
        assert end[0] - start[0] <= abs(omega) * np.linalg.norm(velocity) / 2.0 + 1e-12
    assert pivot[-1, 0] < -1.3 - 0.1  # and it really slid
    turns = np.diff(segment.poses[:, 2])
    lowest = int(np.argmin(segment.poses[:, 2]))
    assert np.all(turns[:lowest] < 0.0)
    assert segment.poses[-1, 2] - segment.poses[lowest, 2] <= 0.01


def check_height_matches_reference(segment, reference):
    """With the pivot on the table top, y = 2 - sin(theta) + 0.2 cos(theta) whatever the sliding, so the reference's
    (theta, y) must lie on ours: interpolating our y at each reference theta, the gap is at most our pivot's rise
    (~0.013, above) + the reference's (<= 0.0025, docs/original_code.md §3.4 points) + the chord error of linear
    interpolation, |y''| dtheta^2 / 8 <= 1.02 * 0.2^2 / 8 = 0.005: 0.02."""
    poses = segment.poses
    assert poses[-1, 2] <= reference[-1, 2]  # ours turns at least as far: every reference theta is covered
    ours = np.interp(-reference[:, 2], -poses[:, 2], poses[:, 1])  # theta decreases: interpolate over -theta
    np.testing.assert_allclose(ours, reference[:, 1], atol=0.02)


def test_fig2_goal1_turns_nearly_upright_and_stops_at_a_new_contact(fig2):
    world = fig2[0]
    segment = fig2_run(fig2, (-2.5, 2.2, -math.pi))
    assert segment.stop is Stop.NEW_CONTACT
    assert segment.moved
    end = segment.poses[-1]
    assert world.env.penetration(world.obj, end) <= PENETRATION
    check_pivot_on_table(world, segment)
    check_height_matches_reference(segment, FIG2_GOAL1)
    # x is not compared point by point: how far the pivot slides is steered by v*, and ours (the log map) slides it
    # to x = -2.09 where the reference's stopped at -1.72, so the recorded points lie up to 0.30 from our path in
    # (x, y, theta) (within 0.08 while theta > -1.1); only its direction (left) is the mode's.
    # The new contact is the short edge's other corner reaching the table: the blade is upright there. It is
    # reported within CONTACT_DISTANCE above the table (the original) or after a back-off to PENETRATION / 2 below
    # it (ours), with the pivot itself up to CONTACT_DISTANCE off the table (above): the 0.4 short edge is then
    # within (CONTACT_DISTANCE + PENETRATION) / 0.4 = 0.0625 rad of flat, i.e. theta of -pi / 2.
    upright = (CONTACT_DISTANCE + PENETRATION) / BLADE_SHORT_EDGE
    assert abs(end[2] + math.pi / 2) <= upright
    assert abs(end[2] - FIG2_GOAL1[-1, 2]) <= upright + CONTACT_DISTANCE / BLADE_SHORT_EDGE  # the recorded -1.5391
    corner = world_point(end, BLADE_TOP_RIGHT)
    assert np.min(np.linalg.norm(segment.end_contacts.points - corner, axis=1)) <= CONTACT_DISTANCE


def test_fig2_goal2_stops_at_zero_velocity_at_the_top_of_the_pivot_manifold(fig2):
    world, _, fingers = fig2
    q_target = np.array([-3.0, 3.5, -math.pi / 3])
    segment = fig2_run(fig2, q_target)
    assert segment.stop is Stop.ZERO_VELOCITY
    end = segment.poses[-1]
    assert world.env.penetration(world.obj, end) <= PENETRATION
    check_pivot_on_table(world, segment)
    check_height_matches_reference(segment, FIG2_GOAL2)
    # y = 3.5 is out of reach (the pivot held on the table keeps y <= 2 + sqrt(1.04) = 3.02), so the motion ends at
    # the mode manifold's point closest to q_rand. Its theta and y: the reference ended at theta -1.1067; ours
    # converges to -1.158, where (y - 3.5) dy/dtheta + (theta + pi/3) = 0 (the Euclidean closest point). 0.1 rad
    # covers that gap (the reference stopped before converging, see below); y then follows from theta (above).
    assert abs(end[2] - FIG2_GOAL2[-1, 2]) <= 0.1
    assert abs(end[1] - FIG2_GOAL2[-1, 1]) <= 0.02
    # x is free on this manifold (the pivot slides left freely), so the closest point matches q_rand's x = -3.
    # Our log-map steering leaves 0.024 to go when the twist falls below ZERO_VELOCITY (its translation is
    # turned by ~dtheta / 2 = 0.055 rad against the remaining |dy| = 0.5): 0.03.
    assert abs(end[0] - q_target[0]) <= 0.03
    # The recorded end's x (-2.3719) is NOT a stationary point of eq. 5 for this mode: there the QP still moves
    # the blade at |v| ~ 0.15 of h = 0.2 (with the original's own v* = R^T (q_rand - q) too), so the recorded run
    # ended early for a reason docs/original_code.md does not record, and its x is not compared.
    recorded = FIG2_GOAL2[-1]
    contacts = world.contacts(recorded)
    delta = q_target - recorded
    v_star = np.r_[se2.rotation(recorded[2]).T @ delta[:2], delta[2]]
    v_star *= 0.2 / np.linalg.norm(v_star)
    still = world.solve(recorded, fingers, contacts, ("left",) * len(contacts), v_star)
    assert still.feasible and np.linalg.norm(still.v) > 0.1


# ---------------------------------------------------------------------------------------------------------------
# A 1 x 1 block on P1's floor (top y = 0, wall face x = 0), friction 0.3, one finger.
# ---------------------------------------------------------------------------------------------------------------

def slide_left(world, q_target, q_start=(3.0, 0.5, 0.0), stepping: Stepping = Stepping()):
    """The block at q_start pushed by a finger at the middle of its right face toward q_target, both floor contacts
    'left', stepping as given."""
    q = np.array(q_start)
    contacts = world.contacts(q)
    # Sliding toward -x is 'left' for a floor contact: its tangent (n_y, -n_x) = (1, 0) is +x.
    return forward_integrate(world, q, q_target, (Finger(0, 1, (0.5, 0.0), RIGHT_FACE),), contacts,
                             modes_by_x(contacts, "left", "left"), stepping)


def test_block_pushed_left_slides_to_the_target(p1):
    world = world_of(p1)
    segment = slide_left(world, (2.0, 0.5, 0.0))
    assert segment.stop is Stop.REACHED
    # Reached: the remaining twist is shorter than REACHED_DISTANCE (1e-2).
    np.testing.assert_allclose(segment.poses[-1], (2.0, 0.5, 0.0), atol=1e-2)
    # Both floor contacts have zero gap, so a.v = 0 at both forbids any vertical motion or turn: exactly, up to
    # the QP's accuracy (QP_RESIDUAL 1e-6).
    np.testing.assert_allclose(segment.poses[:, 1:], np.tile([0.5, 0.0], (len(segment.poses), 1)), atol=1e-6)
    assert np.all(np.diff(segment.poses[:, 0]) < 0.0)
    mu = world.physics.mu_env
    for q_k, contacts_k, solution in zip(segment.poses, segment.contacts, segment.solutions):
        assert len(contacts_k) == 2
        velocity = se2.world_velocity(q_k, solution.v)[:2]  # a pure translation: every point moves like this
        normal, tangential = solution.env_forces[:, 0], solution.env_forces[:, 1]
        assert np.all(normal > 0.0)
        tangents = np.column_stack([contacts_k.normals[:, 1], -contacts_k.normals[:, 0]])
        friction = tangential[:, None] * tangents
        assert np.all(friction @ velocity < 0.0)  # friction opposes the sliding
        np.testing.assert_allclose(np.abs(tangential), mu * normal, rtol=1e-6)  # sliding: on the cone's edge
        # The finger pushes (never pulls) and balances the floor's friction along x (its own friction may carry
        # part of the weight, so the floor's normal forces need not sum to 10). Equilibrium holds to QP_RESIDUAL.
        finger_normal = solution.finger_forces[0, 0]
        assert finger_normal > 0.0
        assert finger_normal == pytest.approx(friction[:, 0].sum(), rel=1e-6)


def test_a_given_first_step_solution_is_used_as_the_first_step(p1):
    """forward_integrate(first=...) takes the caller's first QP solution instead of solving it again: with the
    solution it would compute the segment is the same; with another feasible one, its first step is that one."""
    world = world_of(p1)
    q = np.array([3.0, 0.5, 0.0])
    finger = (Finger(0, 1, (0.5, 0.0), RIGHT_FACE),)
    contacts = world.contacts(q)
    modes = modes_by_x(contacts, "left", "left")
    target = np.array([2.0, 0.5, 0.0])
    plain = forward_integrate(world, q, target, finger, contacts, modes)
    given = forward_integrate(world, q, target, finger, contacts, modes, first=plain.solutions[0])
    np.testing.assert_array_equal(given.poses, plain.poses)
    slower = world.solve(q, finger, contacts, modes, np.array([-0.1, 0.0, 0.0]))
    other = forward_integrate(world, q, target, finger, contacts, modes, first=slower)
    assert other.solutions[0] is slower
    np.testing.assert_allclose(other.poses[1], se2.step(q, slower.v))
    assert other.stop is Stop.REACHED


@pytest.mark.parametrize("left_to_right", [("right", "right"), ("fixed", "fixed"), ("fixed", "right"),
                                           ("right", "fixed"), ("separate", "right"), ("right", "separate")])
def test_a_finger_cannot_pull_the_block(p1, left_to_right):
    """The finger on the right face can only push toward -x: every mode of a move toward +x leaves the block still."""
    world = world_of(p1)
    q = np.array([3.0, 0.5, 0.0])
    finger = (Finger(0, 1, (0.5, 0.0), RIGHT_FACE),)
    contacts = world.contacts(q)
    segment = forward_integrate(world, q, (4.0, 0.5, 0.0), finger, contacts, modes_by_x(contacts, *left_to_right))
    assert segment.stop in (Stop.INFEASIBLE, Stop.ZERO_VELOCITY)
    assert not segment.moved
    np.testing.assert_array_equal(segment.poses, [q])


def test_block_pushed_at_the_top_pivots_about_its_bottom_right_corner(p1):
    # P1's friction 0.3 cannot tip a 1 x 1 block by a horizontal push (tipping needs 5 / 0.95 = 5.3 at the top, the
    # floor holds only 0.3 * 10 = 3 before sliding), so the floor friction is raised to 1 here.
    world = world_of(p1, dataclasses.replace(Physics.from_problem(p1), mu_env=1.0))
    q = np.array([3.0, 0.5, 0.0])
    finger = (Finger(0, 3, (-0.5, 0.45), LEFT_FACE),)
    pivot = np.array([3.5, 0.0])
    turn = -0.3
    q_target = np.r_[pivot + se2.rotation(turn) @ (q[:2] - pivot), turn]
    contacts = world.contacts(q)
    segment = forward_integrate(world, q, q_target, finger, contacts, modes_by_x(contacts, "separate", "fixed"))
    assert segment.stop is Stop.REACHED
    np.testing.assert_allclose(segment.poses[-1], q_target, atol=1e-2)  # REACHED_DISTANCE
    assert np.all(np.diff(segment.poses[:, 2]) < 0.0)
    # 'fixed' makes the corner's velocity zero, and the exponential map of a pure rotation keeps its centre fixed
    # exactly: the corner stays put to the QP's accuracy (1e-6).
    corners = np.array([world_point(q_k, (0.5, -0.5)) for q_k in segment.poses])
    np.testing.assert_allclose(corners, np.tile(pivot, (len(corners), 1)), atol=1e-6)
    # the other bottom corner lifts off the floor
    assert world_point(segment.poses[-1], (-0.5, -0.5))[1] > 0.25


def test_should_stop_interrupts_before_any_step(p1):
    segment = slide_left(world_of(p1), (2.0, 0.5, 0.0), stepping=Stepping(should_stop=lambda: True))
    assert segment.stop is Stop.INTERRUPTED
    assert not segment.moved
    np.testing.assert_array_equal(segment.poses, [(3.0, 0.5, 0.0)])


def test_should_stop_is_asked_before_every_step(p1):
    calls = []

    def third_call():
        calls.append(None)
        return len(calls) >= 3

    segment = slide_left(world_of(p1), (2.0, 0.5, 0.0), stepping=Stepping(should_stop=third_call))
    assert segment.stop is Stop.INTERRUPTED
    assert len(segment.solutions) == 2 and len(segment.poses) == 3
    np.testing.assert_allclose(segment.poses[-1], (2.6, 0.5, 0.0), atol=1e-6)  # two steps of h = 0.2


def test_running_into_the_wall_backs_off_to_the_contact(p1):
    world = world_of(p1)
    segment = slide_left(world, (0.2, 0.5, 0.0), q_start=(0.8, 0.5, 0.0))  # left face at x = 0.3, the wall at 0
    assert segment.stop is Stop.NEW_CONTACT
    assert segment.moved
    end = segment.poses[-1]
    assert world.env.penetration(world.obj, end) <= PENETRATION
    # The back-off lands within PENETRATION / 2 of the wall (a 12-step bisection of a 0.2 step is 5e-5 fine);
    # 0.015 is the contact distance: the wall must be a contact of the final pose.
    left_face = world.obj.posed(end)[:, 0].min()
    assert abs(left_face) <= CONTACT_DISTANCE
    wall = np.isclose(segment.end_contacts.normals[:, 0], 1.0)
    assert np.any(wall) and np.all(np.abs(segment.end_contacts.points[wall, 0]) <= CONTACT_DISTANCE)
    np.testing.assert_allclose(end[1:], (0.5, 0.0), atol=1e-6)


def test_finger_square_hitting_a_neighbour_stops_before_the_collision():
    """P3: the tall 0.78 x 2 box stands between two neighbours 0.11 away, its finger on the top face at (0.3, 1),
    whose 0.25 square reaches x = -0.075, 0.075 short of the right neighbour (x = 0, top y = 1). Pressing down and
    dragging right at the top tips the box about its bottom-right corner (it cannot slide: the push at height 2 would
    tip it first): the square, 0.09 left of the box's right face, reaches the neighbour after about 0.075 / 2 rad
    of turn, the box's own top corner only after 0.11 / 2 rad."""
    problem = load_benchmark("p3_unpacking")
    world = world_of(problem)
    q = np.asarray(problem.start, dtype=float)  # (-0.5, 0, 0): the box spans x in [-0.89, -0.11], y in [-1, 1]
    finger = (Finger(0, 2, (0.3, 1.0), (0.0, -1.0)),)
    assert fingers_ok(problem, world.env, finger, q)
    pivot = np.array([-0.11, -1.0])
    turn = -0.2
    q_target = np.r_[pivot + se2.rotation(turn) @ (q[:2] - pivot), turn]
    contacts = world.contacts(q)
    # a small h so that steps fit before the collision (h = 0.2 would turn ~0.14 rad at once); h must stay above
    # REACHED_DISTANCE (see test_a_step_shorter_than_the_reached_distance_is_not_reached)
    segment = forward_integrate(world, q, q_target, finger, contacts, modes_by_x(contacts, "separate", "fixed"),
                                Stepping(h=0.02))
    assert segment.stop is Stop.FINGER_COLLISION
    assert segment.moved
    end = segment.poses[-1]
    assert fingers_ok(problem, world.env, finger, end)
    assert world.env.penetration(world.obj, end) <= PENETRATION
    # It stopped because of the finger, and not early: repeating the last step (a constant rotation about the
    # pivot) would put the square past the clearance, while the box itself is still clear of the neighbour.
    last_step = se2.body_twist(segment.poses[-2], end)
    assert not fingers_ok(problem, world.env, finger, se2.step(end, last_step))
    assert world.obj.posed(end)[:, 0].max() < -CONTACT_DISTANCE
    corners = np.array([world_point(q_k, (0.39, -1.0)) for q_k in segment.poses])
    np.testing.assert_allclose(corners, np.tile(pivot, (len(corners), 1)), atol=1e-6)  # 'fixed', as in the P1 case


def test_a_step_shorter_than_the_reached_distance_is_not_reached(p1):
    # 1.0 in steps of 0.005: 200 steps
    segment = slide_left(world_of(p1), (2.0, 0.5, 0.0), stepping=Stepping(h=0.005, max_steps=400))
    assert segment.stop is Stop.REACHED and segment.moved
    np.testing.assert_allclose(segment.poses[-1], (2.0, 0.5, 0.0), atol=1e-2)  # REACHED_DISTANCE


def test_the_back_off_pose_has_no_contact_pushing_the_box_into_the_floor(p1):
    world = world_of(p1)
    segment = slide_left(world, (0.2, 0.5, 0.0), q_start=(0.8, 0.5, 0.0))
    assert segment.stop is Stop.NEW_CONTACT
    # The box sits on the floor against the wall: every contact pushes it up (floor) or right (wall), none down.
    normals = segment.end_contacts.normals
    assert np.all(normals[:, 1] >= -1e-9)
    # The wall's face holds the top-left corner. The bottom-left corner lies on the wall's bottom edge, which the
    # floor covers: on the wall's boundary, not inside it, so only the floor touches it.
    for corner, wanted in (((-0.5, 0.5), [(1.0, 0.0)]), ((-0.5, -0.5), [(0.0, 1.0)])):
        at_corner = np.linalg.norm(segment.end_contacts.points - world_point(segment.poses[-1], corner), axis=1) <= 1e-9
        np.testing.assert_allclose(normals[at_corner], wanted, atol=1e-12)


def reference_match(old, q_old, new, q_new) -> list[int]:
    """match_contacts written as full (new x old) numpy gap tables, then the same greedy assignment."""
    if len(old) == 0 or len(new) == 0:
        return [-1] * len(new)
    moving = se2.to_world_arrays(q_new, np.reshape(se2.to_object(q_old, old.points), (-1, 2)))
    turned = np.array(se2.rotate(float(q_new[2] - q_old[2]), old.normals))
    best = np.full((len(new), len(old)), np.inf)
    for points, normals in ((moving, old.normals), (old.points, turned)):
        gap = np.linalg.norm(new.points[:, None, :] - points[None, :, :], axis=2)
        aligned = new.normals @ normals.T > 1.0 - 1e-3
        best = np.minimum(best, np.where(aligned & (gap < 0.02), gap, np.inf))
    match = [-1] * len(new)
    for i in np.argsort(best.min(axis=1), kind="stable"):
        j = int(np.argmin(best[i]))
        if np.isfinite(best[i, j]):
            match[i] = j
            best[:, j] = np.inf
    return match


@pytest.mark.parametrize("seed", range(40))
def test_match_contacts_agrees_with_the_gap_table_reference(seed):
    """Random contact sets moved by small steps, with some contacts jittered, dropped, duplicated or turned."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 6))
    normals = rng.normal(size=(n, 2))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) if n else 1.0
    old = Contacts(rng.uniform(-1, 1, (n, 2)), normals, np.zeros(n))
    q_old = rng.uniform(-1, 1, 3)
    q_new = q_old + rng.normal(scale=0.005, size=3)
    keep = rng.random(n) < 0.8
    carried = se2.to_world_arrays(q_new, np.reshape(se2.to_object(q_old, old.points), (-1, 2)))
    moved = np.where(rng.random((n, 1)) < 0.5, carried, old.points)
    points = moved[keep] + rng.normal(scale=0.008, size=(int(keep.sum()), 2))
    new_normals = old.normals[keep]
    extra = int(rng.integers(0, 3))
    points = np.vstack([points, points[:extra] + rng.normal(scale=0.01, size=(min(extra, len(points)), 2))])
    new_normals = np.vstack([new_normals, new_normals[:extra]])
    order = rng.permutation(len(points))
    new = Contacts(points[order], new_normals[order], np.zeros(len(points)))
    assert match_contacts(old, q_old, new, q_new) == reference_match(old, q_old, new, q_new)


def test_steering_for_h_long_answers_reaches_the_manifold_closest_point_in_few_steps(p1):
    """Pushed along the floor toward a target 2 to the left and 2.5 up, the block can only slide: the mode keeps
    the x part of the twist. A desired twist of length h gives x steps of h |dx| / |r|, shrinking as dx does: 63
    steps, ending 0.012 short of x = 1 when the step falls below ZERO_VELOCITY. Steered so that each answer should
    be h long (the last answer predicting the next), the steps stay between 0.6 h and h until the last two, and
    the block stops at x = 1 exactly (the closest point of its manifold) after 13."""
    segment = slide_left(world_of(p1), (1.0, 3.0, 0.0))
    assert segment.stop is Stop.ZERO_VELOCITY
    lengths = np.array([np.linalg.norm(s.v) for s in segment.solutions])
    assert np.all(lengths <= 0.2 + 1e-9)
    assert np.all(lengths[:-2] >= 0.6 * 0.2)
    assert len(lengths) <= 14
    np.testing.assert_allclose(segment.poses[-1], (1.0, 0.5, 0.0), atol=1e-3)


def test_fingers_pushing_astray_end_the_integration():
    """P7's block free on the table, one finger at the middle of its right side, the target straight along the
    block's long axis: the finger can push it only up and left while turning it (cos 0.47 with the asked motion).
    With min_tracking 0.9 the integration stops before that step; with -1 (the paper) it moves."""
    problem = load_benchmark("p7_planar_passage")
    world = world_of(problem)
    start, target = np.array(problem.start), np.array([-2.0, -0.5, 0.0])
    pusher = [Finger(0, 1, (0.5, 0.0), (-1.0, 0.0))]
    contacts = world.contacts(start)
    assert len(contacts) == 0
    astray = forward_integrate(world, start, target, pusher, contacts, (), Stepping(min_tracking=0.9))
    assert astray.stop is Stop.ASTRAY and not astray.moved
    pushed = forward_integrate(world, start, target, pusher, contacts, (), Stepping(min_tracking=-1.0))
    assert pushed.stop is not Stop.ASTRAY and pushed.moved
    v = pushed.solutions[0].v
    assert float(v @ [0.0, 1.0, 0.0]) / float(np.linalg.norm(v)) < 0.6


def test_no_twist_follows_a_mode_that_allows_no_motion_toward_the_target():
    """The block resting on a separating contact below it, asked to move straight down: the mode's motion toward the
    target is zero, whose direction is noise, so no twist follows it (with min_tracking) and every twist does
    without."""
    problem = load_benchmark("p7_planar_passage")
    world = world_of(problem)
    q = np.array(problem.start)
    below = Contacts(np.array([[q[0], q[1] - 1.0]]), np.array([[0.0, 1.0]]), np.zeros(1))
    down = np.array([0.0, -0.2, 0.0])
    np.testing.assert_allclose(world.mode_velocity(q, below, ("separate",), down), 0.0, atol=1e-9)
    for v in ([0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]):
        assert not world.follows_mode(q, below, ("separate",), down, np.array(v), 0.9)
        assert world.follows_mode(q, below, ("separate",), down, np.array(v), -1.0)


def test_a_step_that_would_clip_an_obstacle_corner_ends_at_it():
    """The puck maze, seed 0 (issue 30's task): the puck pushed over the third block's top-left corner (6.2, 3.0).
    A whole step (h = 0.2) from here ends clear of the block at both ends, but its corner cuts 0.029 deep into the
    block on the way, deeper than the verifier's PENETRATION_INTERPOLATED. The step is cut where the corner meets
    the block: a new contact, and every motion stays within the verifier's bound as the verifier samples it."""
    problem = load_problem(REPO / "examples" / "puck_maze.toml")
    world = world_of(problem)
    start = np.array((6.148154218112, 3.225216099456, 3.675314219703))
    target = start + 2.0 * (np.array((6.308882630668, 3.134060875056, 3.681077655222)) - start)
    fingers = (Finger(0, 0, (0.086016505194, -0.15), (0.0, 1.0)),)
    segment = forward_integrate(world, start, target, fingers, world.contacts(start), ())
    assert segment.stop is Stop.NEW_CONTACT and len(segment.end_contacts) > 0
    for a, b in zip(segment.poses[:-1], segment.poses[1:]):
        times = interpolation_times(vg.body_twist(a, b))
        assert max(vg.penetration(problem, vg.interpolate(a, b, t)) for t in times) <= PENETRATION_INTERPOLATED


def test_a_corner_clipped_between_samples_is_caught_by_the_bound():
    """The mirrored puck maze, seed 0: the motion from step 46 to 47 of the plan the sampled check let through.
    Both ends are clear, and the one interior sample the old check took was within PENETRATION, but the puck's corner cuts 0.0228
    into the block [-2.2, 0, -1, 3] on the way (more than the verifier's PENETRATION_INTERPOLATED). The swept bound
    sees it, and the integrator's check refuses the motion."""
    problem = variants.mirrored(tomllib.loads((REPO / "examples" / "puck_maze.toml").read_text(encoding="utf-8")))
    problem = parse_problem(problem, "puck_maze [mirrored]")
    a = np.array((-2.266784919955, 3.2020808444, 1.35998558262))
    b = np.array((-2.370161329693, 3.041123006603, 1.355271739232))
    xi, env, puck = se2.body_twist(a, b), problem.environment, problem.obj
    dense = max(env.penetration(puck, se2.step(a, t * xi)) for t in np.linspace(0.0, 1.0, 201))
    assert env.penetration(puck, a) == env.penetration(puck, b) == 0.0
    assert env.penetration(puck, se2.step(a, 0.5 * xi)) <= PENETRATION
    assert dense > PENETRATION_INTERPOLATED
    assert env.swept_penetration(puck, a, xi) >= dense
    assert not _clear_inside(world_of(problem), a, xi)


@pytest.mark.parametrize("name", ["p1_move_pivot", "p4_cliff", "p5_obstacle_course"])
def test_a_path_no_finger_ended_is_the_path_of_every_placement(name):
    """In the vertical plane with_fingers(path of fingers A, fingers B) is forward_integrate with B, step for step:
    the same poses, contacts, modes and twists and B's own forces (brute force over the poses of a plan, every mode,
    random placement pairs and two targets)."""
    problem = load_benchmark(name)
    steps = api.plan(problem, seed=0, simplify=False, restarts=False).trajectory.steps
    extender = Extender(problem, Settings().validated())
    world, sampler, rng = extender.world, FingerSampler(problem), np.random.default_rng(3)
    assert world.shares_paths
    checked = shortened = 0
    for step in steps[::max(1, len(steps) // 16)]:
        q = np.array(step.q)
        contacts = world.contacts(q)
        placements = [sampler.sample(rng, range(problem.fingers.count)) for _ in range(16)]
        placements = [f for f in placements if fingers_ok(problem, world.env, f, q)]
        for a, b in zip(placements[::2], placements[1::2]):
            node_a, node_b = Node(q, a, contacts), Node(q, b, contacts)
            for target in (problem.goal_for(q), q + rng.normal(0.0, 0.5, 3)):
                targets = turn_targets(q, target)
                for mode in node_modes(node_a):
                    first_a = extender.first_motion(node_a, a, mode, targets)
                    first_b = extender.first_motion(node_b, b, mode, targets)
                    if first_a is None or first_b is None:
                        continue
                    assert np.array_equal(first_a[0], first_b[0])
                    stepping = Stepping(0.2, 50, extender.settings.min_tracking, until_closest=True)
                    path = forward_integrate(world, q, first_a[0], a, contacts, mode, stepping, first_a[1])
                    if path.stop in (Stop.INFEASIBLE, Stop.FINGER_COLLISION):
                        continue
                    direct = forward_integrate(world, q, first_b[0], b, contacts, mode, stepping, first_b[1])
                    followed = with_fingers(world, path, b, first_b[1])
                    assert np.array_equal(followed.poses, direct.poses)
                    assert followed.modes == direct.modes
                    assert all(np.array_equal(x.points, y.points) for x, y in zip(followed.contacts, direct.contacts))
                    assert np.array_equal(followed.end_contacts.points, direct.end_contacts.points)
                    for x, y in zip(followed.solutions, direct.solutions):
                        assert np.array_equal(x.v, y.v)
                        assert np.array_equal(x.finger_forces, y.finger_forces)
                        assert np.array_equal(x.env_forces, y.env_forces)
                    assert followed.stop is direct.stop or direct.stop is Stop.INFEASIBLE
                    checked += 1
                    shortened += len(direct.solutions) < len(path.solutions)
    assert checked >= 20 and shortened >= 1


def test_a_remembering_world_gives_the_worlds_answers_asked_twice():
    """RememberingWorld.solve, hold, mode_velocity and its geometry equal World's exactly, on first asking and from
    memory (the poses of P5's plan, every mode, random placements and desired twists, and on the tabletop, where it
    solves as World)."""
    def same(x, y):
        assert x.feasible == y.feasible
        for a, b in ((x.v, y.v), (x.finger_forces, y.finger_forces), (x.env_forces, y.env_forces)):
            assert (a is None and b is None) or np.array_equal(a, b)

    rng = np.random.default_rng(5)
    feasible = 0
    for name in ("p5_obstacle_course", "p7_planar_passage"):
        problem = load_benchmark(name)
        world = Extender(problem, Settings().validated()).world
        remembering = RememberingWorld(world.obj, world.env, world.physics, world.problem, world.solver)
        assert isinstance(Extender(problem, Settings().validated(), remember=True).world, RememberingWorld) == (
            name != "p7_planar_passage")
        sampler = FingerSampler(problem)
        steps = api.plan(problem, seed=0, simplify=False, restarts=False).trajectory.steps
        for step in steps[::max(1, len(steps) // 10)]:
            q = np.array(step.q)
            contacts = world.contacts(q)
            fingers = sampler.sample(rng, range(problem.fingers.count))
            same(remembering.hold(q, fingers, contacts), world.hold(q, fingers, contacts))
            xi = rng.normal(0.0, 0.1, 3)
            for _ in range(2):
                remembered = remembering.contacts(q)
                for a, b in zip((remembered.points, remembered.normals, remembered.distances),
                                (contacts.points, contacts.normals, contacts.distances)):
                    assert np.array_equal(a, b)
                for limit in (0.0, PENETRATION):
                    assert remembering.penetrates(q, limit) == world.penetrates(q, limit)
                assert remembering.swept_penetration(q, xi) == world.swept_penetration(q, xi)
            for mode in node_modes(Node(q, fingers, contacts)):
                v = rng.normal(0.0, 0.2, 3)
                for _ in range(2):
                    expected = world.solve(q, fingers, contacts, mode, v)
                    same(remembering.solve(q, fingers, contacts, mode, v), expected)
                    a, b = remembering.mode_velocity(q, contacts, mode, v), world.mode_velocity(q, contacts, mode, v)
                    assert (a is None and b is None) or np.array_equal(a, b)
                    feasible += expected.feasible
    assert feasible >= 20
