"""Quasistatic mechanics: the eq. 5 QP, the limit surface, and solver-failure handling (static equilibrium, the
LP: test_equilibrium.py).

Reference values are docs/original_code.md §3.3 (the original mechanics.py run unchanged). Where the original returned
v = 0 because its QP failed, we expect Solution(feasible=False). Tabletop rows are checked for the physics of OUR
limit-surface model, since the original's was the linear diag(1, 1, 5) model (docs/original_code.md §1.0).
"""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace

import daqp
import numpy as np
import proxsuite
import pytest
import qpsolvers
import quadprog
from scipy.integrate import dblquad

from cmg_ompl import mechanics as m
from cmg_ompl import qp
from cmg_ompl.contact_models import PointFinger
from cmg_ompl.contact_qp import force_model, least_forces
from cmg_ompl.contacts import LocalContacts
from cmg_ompl.mechanics import Physics, closest_feasible_velocity, mean_distance
from cmg_ompl.modes import enumerate_modes
from cmg_ompl.planes import EPS, TABLETOP, VERTICAL
from cmg_ompl.qp import qpsolvers_

from conftest import load_benchmark

BACKENDS = ("proxqp", "daqp", "quadprog")
FLOOR, LEFT_WALL, FROM_RIGHT, FROM_LEFT, FROM_ABOVE = (0, 1), (1, 0), (-1, 0), (1, 0), (0, -1)
UNIT_SQUARE_MEAN = (math.sqrt(2.0) + math.asinh(1.0)) / 6.0  # mean distance from the centre of a unit square


def vertical(f_max=math.inf, mu_env=0.3, mu_finger=0.8) -> Physics:
    """The original's vertical-plane constants (docs/original_code.md §1.0): weight 10, mu_env 0.3, mu_finger 0.8."""
    return Physics(VERTICAL, 10.0, mu_env, PointFinger(mu_finger, f_max), 0.0, 0.0)


def tabletop(f_max=math.inf, support_mu=0.3, r=UNIT_SQUARE_MEAN) -> Physics:
    """A weight-10 object on a table: f_max = support_mu * 10, m_max = f_max * r."""
    return Physics(TABLETOP, 10.0, 0.3, PointFinger(0.8, f_max), 10.0 * support_mu, 10.0 * support_mu * r)


def solve(physics, fingers, env, modes, v, solver="proxqp", theta=0.0) -> m.Solution:
    """closest_feasible_velocity with fingers [(point, normal)] and env [(point, normal, distance)]."""
    return closest_feasible_velocity(physics, theta, pairs(fingers), local(env), tuple(modes),
                                     np.asarray(v, dtype=float), solver=solver)


def pairs(contacts) -> list:
    """(point, normal) pairs of plain floats from [(point, normal, ...)]."""
    return [(tuple(map(float, c[0])), tuple(map(float, c[1]))) for c in contacts]


def local(env) -> LocalContacts:
    """LocalContacts from [(point, normal, distance)]."""
    return LocalContacts(pairs(env), [float(d) for _, _, d in env])


def wrench(point, normal, force) -> np.ndarray:
    """The wrench on the object of the contact force (normal, tangential) at point, t = (n_y, -n_x)."""
    n = np.asarray(normal, dtype=float)
    f = force[0] * n + force[1] * np.array([n[1], -n[0]])
    return np.array([f[0], f[1], point[0] * f[1] - point[1] * f[0]])


# ---------------------------------------------------------------- limit-surface radius


def test_mean_distance_of_unit_square_is_closed_form():
    assert mean_distance([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]) == pytest.approx(0.3826, abs=1e-4)
    assert mean_distance([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]) == pytest.approx(
        UNIT_SQUARE_MEAN, abs=1e-12)


def test_mean_distance_of_fine_polygon_is_disk_value():
    angles = np.linspace(0.0, 2.0 * np.pi, 20000, endpoint=False)
    radius = 2.0
    disk = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    assert mean_distance(disk) == pytest.approx(2.0 * radius / 3.0, rel=1e-6)


def test_mean_distance_ignores_orientation():
    box = [(-0.5, -0.2), (0.5, -0.2), (0.5, 0.2), (-0.5, 0.2)]
    assert mean_distance(box[::-1]) == pytest.approx(mean_distance(box), abs=1e-14)


@pytest.mark.parametrize(("outline", "rectangles"), [
    # origin outside the polygon
    ([(1, 2), (3, 2), (3, 3), (1, 3)], [(1, 2, 3, 3)]),
    # non-convex L with the origin on its inner corner
    ([(-0.5, -0.5), (0.5, -0.5), (0.5, 0), (0, 0), (0, 0.5), (-0.5, 0.5)],
     [(-0.5, -0.5, 0.5, 0), (-0.5, 0, 0, 0.5)]),
    # the T of problem 6, origin at the bar/stem junction (docs/original_code.md §1.8)
    ([(-0.5, 0), (-0.5, 0.5), (0.5, 0.5), (0.5, 0), (0.25, 0), (0.25, -0.5), (-0.25, -0.5), (-0.25, 0)],
     [(-0.5, 0, 0.5, 0.5), (-0.25, -0.5, 0.25, 0)]),
])
def test_mean_distance_matches_numerical_integral(outline, rectangles):
    """Rectangles (x0, y0, x1, y1) tile the outline; scipy's adaptive quadrature of |p| over them is the reference."""
    integral = sum(dblquad(lambda y, x: math.hypot(x, y), x0, x1, y0, y1, epsabs=1e-12)[0]
                   for x0, y0, x1, y1 in rectangles)
    area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rectangles)
    assert mean_distance(outline) == pytest.approx(integral / area, abs=1e-9)


def test_physics_from_problem_reads_every_constant():
    problem = SimpleNamespace(
        plane="tabletop", gravity=10.0, mu=0.3, support_mu=0.5,
        fingers=SimpleNamespace(mu=0.8, max_normal_force=math.inf),
        obj=SimpleNamespace(vertices=np.array([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])),
    )
    physics = Physics.from_problem(problem)
    assert physics == Physics(TABLETOP, 10.0, 0.3, PointFinger(0.8, math.inf), 5.0,
                              pytest.approx(5.0 * UNIT_SQUARE_MEAN))


def test_physics_from_the_tabletop_task_file():
    problem = load_benchmark("p7_planar_passage")
    physics = Physics.from_problem(problem)
    assert physics.plane is TABLETOP and physics.weight == problem.gravity
    assert physics.ls_force == pytest.approx(problem.support_mu * problem.gravity)
    assert physics.ls_moment == pytest.approx(physics.ls_force * mean_distance(problem.obj.vertices))


# ---------------------------------------------------------------- docs/original_code.md §3.3, closest feasible velocity

BLADE_FINGERS = [((-0.942, 0.2), FROM_ABOVE), ((-0.852, 0.2), FROM_ABOVE)]
BLADE_ON_TABLE = [((-1.0, -0.2), FLOOR, 0.0), ((1.0, -0.2), FLOOR, 0.0)]
BLOCK_ON_FLOOR = [((-0.5, -0.2), FLOOR, 0.0), ((0.5, -0.2), FLOOR, 0.0)]
PUSHER_RIGHT = [((0.5, 0.0), FROM_RIGHT)]
PINCH = [((0.5, 0.0), FROM_RIGHT), ((-0.5, 0.0), FROM_LEFT)]
BLOCK_IN_CORNER = [((-0.5, 0.2), LEFT_WALL, 0.0), ((-0.5, -0.2), LEFT_WALL, 0.0), ((-0.5, -0.2), FLOOR, 0.0),
                   ((0.5, -0.2), FLOOR, 0.0)]

FACTS_QP_ROWS = {
    # docs/original_code.md §3.3 row 1: blade on the table slid left by two top fingers.
    "blade F,F,L,L": (vertical(15), 0.0, BLADE_FINGERS, BLADE_ON_TABLE, "LL", (-1, 0, 0), (-1, 0, 0)),
    # row 2 (debug.py's contacts are not recorded in docs/original_code.md; row 1's fingers are used).
    "blade F,F,R,R": (vertical(6), 0.0, BLADE_FINGERS, BLADE_ON_TABLE, "RR", (1, 0, 0), (1, 0, 0)),
    # row 3: the 1 x 0.4 block against the left wall pivots about its lower-left corner; f_max 100.
    "corner pivot": (vertical(100), 0.0, PUSHER_RIGHT, BLOCK_IN_CORNER, "RSRS", (0, 0, 1),
                     (0.15504, 0.38760, 0.77519)),
    # row 4: pinched against a wall at theta = -pi/8, wall contact sticking (f_max not recorded; 100 used).
    "pinch tilted": (vertical(100), -np.pi / 8, [((0.2, 0.0), FROM_RIGHT)], [((-0.2, 0.0), LEFT_WALL, 0.0)], "F",
                     (0, 0, 1), (0, 0.19231, 0.96154)),
    # rows 5-7: the block on the floor, pushed by a finger on its right side.
    "push left": (vertical(100), 0.0, PUSHER_RIGHT, BLOCK_ON_FLOOR, "LL", (-1, 0, 0), (-1, 0, 0)),
    "pull right": (vertical(100), 0.0, PUSHER_RIGHT, BLOCK_ON_FLOOR, "RR", (1, 0, 0), None),
    "push left, f_max 2": (vertical(2), 0.0, PUSHER_RIGHT, BLOCK_ON_FLOOR, "LL", (-1, 0, 0), None),
}
LETTER_MODE = {"S": "separate", "F": "fixed", "L": "left", "R": "right"}


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("row", FACTS_QP_ROWS)
def test_facts_qp_rows(row, solver):
    """docs/original_code.md §3.3: v within 1e-3; the original's v = 0 from a failed QP is feasible=False here."""
    physics, theta, fingers, env, word, v_desired, expected = FACTS_QP_ROWS[row]
    result = solve(physics, fingers, env, [LETTER_MODE[c] for c in word], v_desired, solver, theta)
    if expected is None:
        assert not result.feasible
        assert result.v is None and result.finger_forces is None and result.env_forces is None
    else:
        assert result.feasible
        np.testing.assert_allclose(result.v, expected, atol=1e-3)


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("row", [r for r, values in FACTS_QP_ROWS.items() if values[-1] is not None])
def test_facts_qp_rows_forces_balance_gravity(row, solver):
    physics, theta, fingers, env, word, v_desired, _ = FACTS_QP_ROWS[row]
    modes = [LETTER_MODE[c] for c in word]
    result = solve(physics, fingers, env, modes, v_desired, solver, theta)
    total = sum(wrench(p, n, f) for (p, n), f in zip(fingers, result.finger_forces))
    total = total + sum(wrench(p, n, f) for (p, n, _), f in zip(env, result.env_forces))
    np.testing.assert_allclose(total, [10 * np.sin(theta), 10 * np.cos(theta), 0.0], atol=1e-5)
    fn, ft = result.finger_forces.T
    assert np.all(fn >= -1e-6) and np.all(np.abs(ft) <= 0.8 * fn + 1e-6) and np.all(fn <= physics.finger.fn_max + 1e-5)
    for mode, (normal, tangential) in zip(modes, result.env_forces):
        if mode == "separate":
            assert normal == pytest.approx(0.0, abs=1e-9) and tangential == pytest.approx(0.0, abs=1e-9)
        else:
            assert normal >= -1e-6
            friction = {"fixed": None, "right": -0.3 * normal, "left": 0.3 * normal}[mode]
            if friction is None:
                assert abs(tangential) <= 0.3 * normal + 1e-6
            else:
                assert tangential == pytest.approx(friction, abs=1e-6)


# ---------------------------------------------------------------- hand-derived vertical cases


@pytest.mark.parametrize("solver", BACKENDS)
def test_block_slid_right_by_a_frictionless_finger_needs_mu_weight(solver):
    """Finger at (-0.5, 0) pushing +x; floor friction 0.3 * 10 opposes: f_n = 3. Moments about the origin:
    0.5 (N2 - N1) = 0.2 * 0.3 * 10, N1 + N2 = 10 -> N1 = 4.4, N2 = 5.6."""
    result = solve(vertical(mu_finger=0.0), [((-0.5, 0.0), FROM_LEFT)], BLOCK_ON_FLOOR, ["right", "right"],
                   (0.2, 0.0, 0.0), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, (0.2, 0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(result.finger_forces, [[3.0, 0.0]], atol=1e-5)
    np.testing.assert_allclose(result.env_forces, [[4.4, -0.3 * 4.4], [5.6, -0.3 * 5.6]], atol=1e-5)


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize(("mode", "finger", "force"), [
    ("right", ((-0.5, 0.0), FROM_LEFT), 10 * (0.5 + 0.3 * math.cos(math.pi / 6))),   # pushed up the slope
    ("left", ((-0.5, 0.0), FROM_LEFT), 10 * (0.5 - 0.3 * math.cos(math.pi / 6))),    # held back going down
])
def test_block_on_a_30_degree_slope(mode, finger, force, solver):
    """The block rests on a slope tilted +30 deg (object x up the slope): gravity along x is -10 sin 30."""
    result = solve(vertical(mu_finger=0.0), [finger], BLOCK_ON_FLOOR, [mode, mode],
                   (0.1 if mode == "right" else -0.1, 0.0, 0.0), solver, theta=math.pi / 6)
    assert result.feasible
    assert result.finger_forces[0, 0] == pytest.approx(force, abs=1e-5)


@pytest.mark.parametrize("solver", BACKENDS)
def test_block_on_a_slope_slides_down_unbalanced(solver):
    slides_down = solve(vertical(mu_env=0.3), [], BLOCK_ON_FLOOR, ["left", "left"], (-0.1, 0, 0), solver,
                        theta=math.pi / 6)
    assert not slides_down.feasible  # quasistatic: unbalanced sliding has no equilibrium


@pytest.mark.parametrize("solver", BACKENDS)
def test_velocity_is_the_projection_onto_the_mode(solver):
    """Two floor contacts sliding left: v_y = 0, omega = 0, v_x <= 0; v_d = (-1, 2, 3) projects to (-1, 0, 0)."""
    result = solve(vertical(100), PUSHER_RIGHT, BLOCK_ON_FLOOR, ["left", "left"], (-1.0, 2.0, 3.0), solver)
    np.testing.assert_allclose(result.v, (-1.0, 0.0, 0.0), atol=1e-6)
    blocked = solve(vertical(100), PUSHER_RIGHT, BLOCK_ON_FLOOR, ["left", "left"], (1.0, 2.0, 3.0), solver)
    np.testing.assert_allclose(blocked.v, (0.0, 0.0, 0.0), atol=1e-6)  # zero is feasible; the caller decides


@pytest.mark.parametrize("solver", ("daqp", "quadprog"))
def test_mode_velocity_is_the_vertical_twist_whatever_the_fingers(solver):
    """Random fingers on the block on the floor against the wall, every mode, random twists: where the QP is feasible
    its twist is mode_velocity's, which sees no fingers."""
    rng = np.random.default_rng(7)
    env = BLOCK_IN_CORNER
    points, normals = np.array([p for p, _, _ in env]), np.array([n for _, n, _ in env])
    distances = rng.uniform(-0.005, 0.005, len(env))
    sides = [((0.5, 0.0), FROM_RIGHT), ((0.0, 0.2), FROM_ABOVE), ((-0.5, 0.0), FROM_LEFT)]
    compared = 0
    for mode in enumerate_modes(points, normals):
        for _ in range(12):
            fingers = [sides[k] for k in rng.choice(3, size=int(rng.integers(1, 3)), replace=False)]
            v_d = rng.normal(size=3) * 0.2
            result = solve(vertical(100), fingers, [(p, n, d) for (p, n, _), d in zip(env, distances)], mode, v_d,
                           solver)
            contacts = LocalContacts(pairs(env), distances.tolist())
            alone = m.mode_velocity(contacts, mode, v_d, solver)
            if result.feasible:
                compared += 1
                np.testing.assert_array_equal(result.v, alone)
    assert compared > 20


@pytest.mark.parametrize("solver", BACKENDS)
def test_free_object_held_by_fingers_moves_as_desired(solver):
    result = solve(vertical(10), PINCH, [], [], (0.1, -0.2, 0.3), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, (0.1, -0.2, 0.3), atol=1e-9)
    assert result.env_forces.shape == (0, 2)


@pytest.mark.parametrize("solver", BACKENDS)
def test_redundant_sticking_rows_give_zero_velocity(solver):
    """Both floor contacts fixed: their tangential rows are identical; only v = 0 remains."""
    result = solve(vertical(), [], BLOCK_ON_FLOOR, ["fixed", "fixed"], (0.3, 0.1, -0.2), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, 0.0, atol=1e-6)
    np.testing.assert_allclose(result.env_forces[:, 0].sum(), 10.0, atol=1e-5)


@pytest.mark.parametrize("solver", BACKENDS)
def test_depths_correct_the_normal_velocity(solver):
    """Non-separating rows ask a.v = -d: a penetration of 0.01 is pushed out, a gap of 0.01 closed."""
    sinking = [((-0.5, -0.2), FLOOR, -0.01), ((0.5, -0.2), FLOOR, -0.01)]
    result = solve(vertical(100), PUSHER_RIGHT, sinking, ["left", "left"], (-0.2, 0, 0), solver)
    np.testing.assert_allclose(result.v, (-0.2, 0.01, 0.0), atol=1e-6)
    hovering = [((-0.5, -0.2), FLOOR, 0.01), ((0.5, -0.2), FLOOR, 0.01)]
    result = solve(vertical(100), PUSHER_RIGHT, hovering, ["separate", "separate"], (0, -1.0, 0), solver)
    assert not result.feasible  # one pushing finger cannot hold the weight
    result = solve(vertical(10), PINCH, hovering, ["separate", "separate"], (0, -1.0, 0), solver)
    np.testing.assert_allclose(result.v, (0.0, -0.01, 0.0), atol=1e-6)  # separate: a.v >= -d


@pytest.mark.parametrize("solver", BACKENDS)
def test_inconsistent_contacts_are_infeasible(solver):
    """The same point, both fixed, at distances 0 and 0.01: a.v cannot equal both 0 and -0.01."""
    env = [((0.0, -0.2), FLOOR, 0.0), ((0.0, -0.2), FLOOR, 0.01)]
    assert not solve(vertical(), [], env, ["fixed", "fixed"], (0, 0, 0), solver).feasible


def test_modes_must_match_the_contacts():
    with pytest.raises(ValueError, match="one mode"):
        solve(vertical(), [], BLOCK_ON_FLOOR, ["fixed"], (0, 0, 0))
    with pytest.raises(ValueError, match="one mode"):
        solve(vertical(), [], BLOCK_ON_FLOOR, ["fixed", "stuck"], (0, 0, 0))


# ---------------------------------------------------------------- tabletop limit surface


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_push_through_the_centre(solver):
    """docs/original_code.md §3.3 tabletop row 1: v parallel to v_d; the finger supplies exactly the table friction
    f_max = 3. The regularisation shrinks v by 1 / (1 + EPS), which is also the original's -0.19980."""
    result = solve(tabletop(), PUSHER_RIGHT, [], [], (-0.2, 0.0, 0.0), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, (-0.2 / (1 + EPS), 0.0, 0.0), atol=1e-7)
    np.testing.assert_allclose(result.v, (-0.19980, 0.0, 0.0), atol=1e-5)
    np.testing.assert_allclose(result.finger_forces, [[3.0, 0.0]], atol=1e-5)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_push_off_centre_rotates(solver):
    """docs/original_code.md §3.3 tabletop row 2, finger at (0.5, 0.1): the original gave (-0.19972, -0.00039, 0.00396);
    ours has the same signs (counter-clockwise turn, drift to -y) and its wrench lies ON the limit surface:
    A^-1 v / |v|_A^-1."""
    physics = tabletop()
    fingers = [((0.5, 0.1), FROM_RIGHT)]
    result = solve(physics, fingers, [], [], (-0.2, 0.0, 0.0), solver)
    assert result.feasible
    v = result.v
    assert v[0] < -0.15 and v[1] < 0.0 and v[2] > 0.0
    np.testing.assert_allclose(wrench(*fingers[0], result.finger_forces[0]), limit_surface_wrench(physics, v),
                               atol=1e-6)
    assert abs(result.finger_forces[0, 1]) <= 0.8 * result.finger_forces[0, 0] + 1e-9


def limit_surface_wrench(physics, v) -> np.ndarray:
    """A^-1 v / |v|_A^-1: the wrench the contacts supply while the object slides on the table at twist v."""
    a_inv_v = np.array([physics.ls_force ** 2 * v[0], physics.ls_force ** 2 * v[1], physics.ls_moment ** 2 * v[2]])
    return a_inv_v / math.sqrt(v @ a_inv_v)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_finger_limit_applies(solver):
    """A push through the centre needs f_n = f_max = 3 at any speed: a finger limited to 3.1 pushes; one limited to
    2.9 leaves the block at rest (static table friction holds it), with no contact force."""
    moving = solve(tabletop(f_max=3.1), PUSHER_RIGHT, [], [], (-0.01, 0, 0), solver)
    np.testing.assert_allclose(moving.v, (-0.01 / (1 + EPS), 0, 0), atol=1e-7)
    for speed in (0.2, 0.01):
        held = solve(tabletop(f_max=2.9), PUSHER_RIGHT, [], [], (-speed, 0, 0), solver)
        assert held.feasible
        np.testing.assert_allclose(held.v, 0.0, atol=1e-6)
        # proxqp's ~1e-8 in beta becomes ~1e-8 f_max^2 / |v_d|_A^-1 in newtons
        np.testing.assert_allclose(held.finger_forces, 0.0, atol=1e-4)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_weak_off_centre_push_turns_within_the_limit(solver):
    """Off centre, the unlimited push needs f_n = 2.95; limited to 2.9 the finger leans on its friction and turns the
    block the other way. The answer is exactly feasible: f_n <= 2.9 and the wrench on the limit surface."""
    physics, fingers = tabletop(f_max=2.9), [((0.5, 0.1), FROM_RIGHT)]
    free = solve(tabletop(), fingers, [], [], (-0.2, 0, 0), solver)
    assert free.finger_forces[0, 0] == pytest.approx(2.9498, abs=1e-4)
    result = solve(physics, fingers, [], [], (-0.2, 0, 0), solver)
    assert result.feasible
    assert result.v[0] < -0.1 and result.v[2] < 0.0 < free.v[2]
    assert result.finger_forces[0, 0] <= 2.9 * (1 + 1e-6)
    assert abs(result.finger_forces[0, 1]) <= 0.8 * result.finger_forces[0, 0] + 1e-9
    np.testing.assert_allclose(wrench(*fingers[0], result.finger_forces[0]), limit_surface_wrench(physics, result.v),
                               atol=1e-6)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_free_object_rests(solver):
    result = solve(tabletop(), [], [], [], (0.2, 0.1, 0.3), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, 0.0, atol=1e-9)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_push_into_a_wall_stops(solver):
    """A block pushed into a wall it sticks to: v = 0, the finger force is balanced by the wall."""
    result = solve(tabletop(f_max=5), PUSHER_RIGHT, [((-0.5, 0.0), LEFT_WALL, 0.0)], ["fixed"], (-0.2, 0, 0), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, 0.0, atol=1e-6)


@pytest.mark.parametrize("solver", BACKENDS)
def test_tabletop_frictionless_table_needs_no_force(solver):
    result = solve(tabletop(support_mu=0.0), PUSHER_RIGHT, [], [], (-0.2, 0.05, 0.1), solver)
    assert result.feasible
    np.testing.assert_allclose(result.v, (-0.2, 0.05, 0.1), atol=1e-6)
    np.testing.assert_allclose(result.finger_forces, 0.0, atol=1e-6)


# ---------------------------------------------------------------- backends agree


def random_cases(count: int):
    """Seeded random desired twists, in every kinematically feasible mode of the 1 x 0.4 block in the corner, with
    two fingers, in both planes."""
    rng = np.random.default_rng(7)
    fingers = [((0.1, 0.2), FROM_ABOVE), ((0.5, 0.05), FROM_RIGHT)]
    modes = enumerate_modes(np.array([p for p, _, _ in BLOCK_IN_CORNER]), np.array([n for _, n, _ in BLOCK_IN_CORNER]))
    for i in range(count):
        physics = vertical(100) if i % 2 else tabletop(100)
        yield physics, fingers, BLOCK_IN_CORNER, list(modes[i % len(modes)]), rng.normal(size=3) * 0.2


def test_backends_agree_on_random_cases():
    outcomes = set()
    for physics, fingers, env, modes, v_desired in random_cases(160):
        results = [solve(physics, fingers, env, modes, v_desired, solver) for solver in BACKENDS]
        assert len({r.feasible for r in results}) == 1, (physics.plane.name, modes, v_desired)
        moving = results[0].feasible and np.linalg.norm(results[0].v) > 1e-3
        outcomes.add((physics.plane.name, results[0].feasible, moving))
        if results[0].feasible:
            for other in results[1:]:
                np.testing.assert_allclose(other.v, results[0].v, atol=1e-4)
    assert {("vertical", True, True), ("vertical", False, False), ("tabletop", True, True)} <= outcomes


def test_qpsolvers_route_gives_the_same_answers(monkeypatch):
    """A solver without a direct backend goes through qpsolvers.solve_qp with default settings; for daqp that must
    not matter. (Through qpsolvers, proxqp stops at eps_abs 1e-3, which the residual check rightly rejects, and
    quadprog lacks QUADPROG_SLACK, so it reports degenerate QPs infeasible.)"""
    solver = "daqp"
    cases = list(random_cases(40))
    direct = [solve(*case, solver=solver) for case in cases]
    monkeypatch.setitem(qp._BACKENDS, solver, functools.partial(qpsolvers_.solve, solver=solver))
    for case, expected in zip(cases, direct):
        result = solve(*case, solver=solver)
        assert result.feasible == expected.feasible
        if expected.feasible:
            np.testing.assert_allclose(result.v, expected.v, atol=1e-4)


# ---------------------------------------------------------------- solver failures are values

PUSH_LEFT = (vertical(100), PUSHER_RIGHT, BLOCK_ON_FLOOR, ["left", "left"], (-1, 0, 0))


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("answer", [None, "zeros", "nan"])
def test_bad_backend_answers_are_infeasible(solver, answer, monkeypatch):
    """None, a point violating the constraints (zero forces cannot hold the weight), or NaN: all infeasible."""
    def fake(qp):
        if answer is None:
            return None
        return np.zeros(len(qp.q)) if answer == "zeros" else np.full(len(qp.q), np.nan)

    monkeypatch.setitem(qp._BACKENDS, solver, fake)
    assert not solve(*PUSH_LEFT, solver=solver).feasible
    physics = vertical(100)
    forces = force_model(physics.finger, physics.mu_env, pairs([((0.5, 0.0), FROM_RIGHT)]), pairs(BLOCK_ON_FLOOR),
                         ("fixed", "fixed"))
    assert least_forces(forces, VERTICAL.load_wrench(physics, 0.0).tolist(), solver) is None


def test_daqp_failure_flag_is_infeasible(monkeypatch):
    monkeypatch.setattr(daqp, "solve", lambda *args, **kwargs: (np.zeros(args[1].size), 0.0, -1, {}))
    assert not solve(*PUSH_LEFT, solver="daqp").feasible


def test_proxqp_unsolved_status_is_infeasible(monkeypatch):
    solve_dense = proxsuite.proxqp.dense.solve

    def unsolved(*args, **kwargs):
        result = solve_dense(*args, **kwargs)
        return SimpleNamespace(x=result.x, info=SimpleNamespace(
            status=proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED))

    monkeypatch.setattr(proxsuite.proxqp.dense, "solve", unsolved)
    assert not solve(*PUSH_LEFT, solver="proxqp").feasible


def test_quadprog_inconsistent_error_is_infeasible_other_errors_are_logged(monkeypatch, caplog):
    def inconsistent(*args):
        raise ValueError("constraints are inconsistent, no solution")

    monkeypatch.setattr(quadprog, "solve_qp", inconsistent)
    assert not solve(*PUSH_LEFT, solver="quadprog").feasible

    def broken(*args):
        raise ValueError("matrix G is not positive definite")

    monkeypatch.setattr(quadprog, "solve_qp", broken)
    monkeypatch.setattr(qp, "_LOGGED_ERRORS", set())
    assert not solve(*PUSH_LEFT, solver="quadprog").feasible
    assert "positive definite" in caplog.text


@pytest.mark.parametrize("outcome", ["none", "raise"])
def test_qpsolvers_failure_is_infeasible(outcome, monkeypatch):
    def failing(*args, **kwargs):
        if outcome == "raise":
            raise qpsolvers.SolverError("solver failed")
        return None

    monkeypatch.setitem(qp._BACKENDS, "daqp", functools.partial(qpsolvers_.solve, solver="daqp"))
    monkeypatch.setattr(qpsolvers, "solve_qp", failing)
    assert not solve(*PUSH_LEFT, solver="daqp").feasible
    assert not solve(tabletop(), PUSHER_RIGHT, [], [], (-0.2, 0, 0), solver="daqp").feasible
