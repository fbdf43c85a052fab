"""Polygons, contacts, penetration depth and square clearance (cmg_ompl.geometry)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import shapely
from shapely.ops import nearest_points

from cmg_ompl import se2
from cmg_ompl.contacts import Contacts, Environment, LocalContacts
from cmg_ompl.polygons import Polygon, polygon_problems
from cmg_ompl.loader import load_problem
from cmg_ompl.tolerances import CONTACT_DISTANCE, FINGER_CLEARANCE, PENETRATION
from conftest import PROBLEM_FILES

ROOT_HALF = 1.0 / math.sqrt(2.0)
T_SHAPE = [(-0.5, 0.0), (-0.5, 0.5), (0.5, 0.5), (0.5, 0.0), (0.25, 0.0), (0.25, -0.5), (-0.25, -0.5), (-0.25, 0.0)]
U_CUP = [(-0.6, -1.0), (0.6, -1.0), (0.6, 0.0), (0.3, 0.0), (0.3, -0.6), (-0.3, -0.6), (-0.3, 0.0), (-0.6, 0.0)]
P1_FLOOR, P1_WALL = Polygon.aabb(-1.0, -1.0, 4.0, 0.0), Polygon.aabb(-1.0, 0.0, 0.0, 4.0)  # problems/p1_move_pivot
P7_BOXES = [(-4.5, -4.0, 4.5, -2.5), (-4.5, -2.5, -3.0, 4.0), (-1.0, -2.5, 3.0, 0.0), (3.0, -2.5, 4.5, 4.0),
            (-1.2, 1.3, 1.2, 4.0), (-4.5, 4.0, 4.5, 5.5)]  # docs/original_code.md §1.9
FLOOR = Polygon.aabb(-5.0, -1.0, 5.0, 0.0)
UNIT = Polygon.box(1.0, 1.0)


def rows(contacts: Contacts | LocalContacts) -> np.ndarray:
    """The contacts (world or object frame) as rows (px, py, nx, ny, d), sorted, for order-free comparison."""
    distances = contacts.gaps if isinstance(contacts, LocalContacts) else contacts.distances
    table = np.column_stack([contacts.points, contacts.normals, distances])
    return table[np.lexsort(np.round(table, 9).T[::-1])]


def assert_contacts(contacts: Contacts | LocalContacts, expected) -> None:
    """The contacts are exactly the expected (px, py, nx, ny, d) rows, in any order."""
    wanted = np.array(expected, dtype=float).reshape(-1, 5)
    np.testing.assert_allclose(rows(contacts), wanted[np.lexsort(np.round(wanted, 9).T[::-1])], atol=1e-9)


# --- Polygon ----------------------------------------------------------------------------------------------------

def test_box_layout_and_normals():
    box = Polygon.box(2.0, 0.4)
    np.testing.assert_array_equal(box.vertices, [[-1, -0.2], [1, -0.2], [1, 0.2], [-1, 0.2]])
    assert box.ccw and box.convex and box.area == pytest.approx(0.8) and box.signed_area == pytest.approx(0.8)
    np.testing.assert_allclose(box.edge_lengths, [2.0, 0.4, 2.0, 0.4])
    np.testing.assert_allclose(box.inward_normals, [[0, 1], [-1, 0], [0, -1], [1, 0]], atol=1e-15)
    np.testing.assert_allclose(box.outward_normals, -box.inward_normals)
    np.testing.assert_array_equal(box.edge_ends, np.roll(box.edge_starts, -1, axis=0))
    assert not box.vertices.flags.writeable


def test_aabb_is_ccw_from_the_lower_left_corner():
    box = Polygon.aabb(-1.0, 2.0, 3.0, 5.0)
    np.testing.assert_array_equal(box.vertices, [[-1, 2], [3, 2], [3, 5], [-1, 5]])
    assert box.ccw and box.area == pytest.approx(12.0)


def test_clockwise_input_gets_inward_normals_into_the_polygon():
    box = Polygon(np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]]))
    assert not box.ccw and box.signed_area == pytest.approx(-4.0) and box.area == pytest.approx(4.0)
    np.testing.assert_allclose(box.inward_normals, [[1, 0], [0, -1], [-1, 0], [0, 1]], atol=1e-15)


def test_t_shape_is_clockwise_and_not_convex():
    t = Polygon(np.array(T_SHAPE))
    assert not t.ccw and not t.convex and t.is_simple()
    assert t.area == pytest.approx(0.5 * 1.0 + 0.5 * 0.5)
    np.testing.assert_allclose(t.inward_normals[1], [0, -1], atol=1e-15)  # the bar's top face
    np.testing.assert_allclose(t.inward_normals[3], [0, 1], atol=1e-15)   # the underside of the right overhang
    np.testing.assert_allclose(t.inward_normals[4], [-1, 0], atol=1e-15)  # the stem's right side


def test_posed_vertices():
    world = UNIT.posed([1.0, 2.0, math.pi / 2])
    np.testing.assert_allclose(world, [[1.5, 1.5], [1.5, 2.5], [0.5, 2.5], [0.5, 1.5]], atol=1e-12)


@pytest.mark.parametrize(("vertices", "fault"), [
    ([(0, 0), (1, 1), (1, 0), (0, 1)], "polygon is self-intersecting"),           # bowtie
    ([(0, 0), (2, 0), (1, 0), (1, 1)], "polygon is self-intersecting"),           # edge folds back on itself
    ([(0, 0), (2, 0), (2, 2), (1, 0.0), (0, 2)], "polygon is self-intersecting"),  # a vertex on another edge
    ([(0, 0), (1, 1), (2, 2)], "polygon has zero area"),                          # collinear
    ([(0, 0), (1, 0)], "polygon needs at least 3 vertices"),
    ([(0, 0), (1, 0), (1, 1), (1, 0)], "repeated vertex 3 (same as vertex 1)"),
    ([(0, 0), (1, 0), (float("nan"), 1)], "polygon vertices must be finite"),
])
def test_polygon_problems_names_the_fault(vertices, fault):
    assert polygon_problems(vertices) == fault


@pytest.mark.parametrize("vertices", [T_SHAPE, U_CUP, [(0, 0), (1, 0), (2, 0), (2, 1)], [(0, 0), (0, 1), (1, 0)]])
def test_polygon_problems_accepts_simple_polygons(vertices):
    assert polygon_problems(vertices) is None  # including a straight (collinear) vertex and a CW triangle


def test_polygon_rejects_what_leaves_its_arrays_undefined():
    with pytest.raises(ValueError, match="zero area"):
        Polygon(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))
    with pytest.raises(ValueError, match="repeated vertex"):
        Polygon(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="at least 3"):
        Polygon(np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert not Polygon(np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]])).is_simple()  # a bowtie


# --- contacts -----------------------------------------------------------------------------------------------------

def test_box_resting_on_a_floor_touches_at_its_bottom_corners():
    contacts = Environment([FLOOR]).contacts(UNIT, [0.3, 0.5, 0.0])
    assert_contacts(contacts, [(-0.2, 0, 0, 1, 0), (0.8, 0, 0, 1, 0)])


def test_contacts_in_the_object_frame():
    q = np.array([0.7, 0.5, 0.0])
    local = Environment([FLOOR]).contacts(UNIT, q).in_object_frame(q)
    assert_contacts(local, [(-0.5, -0.5, 0, 1, 0), (0.5, -0.5, 0, 1, 0)])
    q = np.array([ROOT_HALF, ROOT_HALF, -math.pi / 4])
    world = Environment([P1_FLOOR, P1_WALL]).contacts(UNIT, q)
    local = world.in_object_frame(q)
    np.testing.assert_allclose(se2.to_world_arrays(q, local.points), world.points, atol=1e-12)
    np.testing.assert_allclose(se2.rotate(q[2], local.normals), world.normals, atol=1e-12)


def test_box_tilted_into_the_corner_touches_floor_and_wall():
    # The P1 goal: the unit box at 45 degrees, one corner on the floor and one on the wall.
    contacts = Environment([P1_FLOOR, P1_WALL]).contacts(UNIT, [ROOT_HALF, ROOT_HALF, -math.pi / 4])
    assert_contacts(contacts, [(ROOT_HALF, 0, 0, 1, 0), (0, ROOT_HALF, 1, 0, 0)])


def test_box_in_the_corner_matches_the_original_contact_set():
    # docs/original_code.md §3.2: floor (-0.5, -0.5), (0.5, -0.5) with n = (0, 1);
    # wall (-0.5, -0.5), (-0.5, 0.5) with n = (1, 0).
    q = np.array([0.5, 0.5, 0.0])
    local = Environment([P1_FLOOR, P1_WALL]).contacts(UNIT, q).in_object_frame(q)
    assert_contacts(local, [(-0.5, -0.5, 0, 1, 0), (0.5, -0.5, 0, 1, 0), (-0.5, -0.5, 1, 0, 0),
                            (-0.5, 0.5, 1, 0, 0)])


def test_t_shape_top_face_touches_the_palm():
    palm = Polygon.aabb(-1.5, 1.5, 1.5, 2.0)  # problems/p6_inhand_t.toml
    contacts = Environment([palm]).contacts(Polygon(np.array(T_SHAPE)), [0.0, 1.0, 0.0])
    assert_contacts(contacts, [(-0.5, 1.5, 0, -1, 0), (0.5, 1.5, 0, -1, 0)])


def test_lifted_box_has_no_contacts():
    contacts = Environment([FLOOR]).contacts(UNIT, [0.0, 1.0, 0.0])
    assert len(contacts) == 0 and contacts.points.shape == (0, 2) and contacts.normals.shape == (0, 2)


def test_contact_threshold_includes_slightly_separated_points():
    env = Environment([FLOOR])
    assert_contacts(env.contacts(UNIT, [0.0, 0.51, 0.0]), [(-0.5, 0.01, 0, 1, 0.01), (0.5, 0.01, 0, 1, 0.01)])
    assert CONTACT_DISTANCE == 0.015  # docs/original_code.md §2.6
    assert len(env.contacts(UNIT, [0.0, 0.52, 0.0])) == 0
    assert len(env.contacts(UNIT, [0.0, 0.51, 0.0], threshold=0.005)) == 0


def test_tilted_box_reports_each_corner_within_the_threshold():
    # Tilted by 0.01 rad about its lower-left corner on the floor: the lower-right corner rises 0.01.
    theta = 0.01
    centre = se2.to_world_arrays([-0.5, 0.0, theta], [0.5, 0.5])
    contacts = Environment([FLOOR]).contacts(UNIT, [*centre, theta])
    rise = math.sin(theta)
    assert_contacts(contacts, [(-0.5, 0, 0, 1, 0), (-0.5 + math.cos(theta), rise, 0, 1, rise)])


def test_sunk_box_reports_penetrating_corners_against_their_closest_edge():
    contacts = Environment([FLOOR]).contacts(UNIT, [0.0, 0.495, 0.0])
    assert_contacts(contacts, [(-0.5, -0.005, 0, 1, -0.005), (0.5, -0.005, 0, 1, -0.005)])
    # Near the floor's right end the sunk corner is closer to the floor's side than to its top; the floor's
    # corner, 0.002 beside the box's right face, is a separated contact of that face.
    contacts = Environment([FLOOR]).contacts(UNIT, [4.498, 0.495, 0.0])
    assert_contacts(contacts, [(3.998, -0.005, 0, 1, -0.005), (4.998, -0.005, 1, 0, -0.002),
                               (5.0, 0.0, -1, 0, 0.002)])


def test_flush_corners_give_the_face_normal_only_once():
    # A box on a pedestal of its own width: each corner sits on a pedestal corner and is found from both sides.
    pedestal = Polygon.aabb(-0.5, -1.0, 0.5, 0.0)
    contacts = Environment([pedestal]).contacts(UNIT, [0.0, 0.5, 0.0])
    assert_contacts(contacts, [(-0.5, 0, 0, 1, 0), (0.5, 0, 0, 1, 0)])


def test_convex_corners_tip_to_tip_give_the_two_extreme_normals():
    obstacle = Polygon.aabb(0.0, -1.0, 1.0, 0.0)
    contacts = Environment([obstacle]).contacts(UNIT, [-0.5, 0.5, 0.0])
    assert_contacts(contacts, [(0, 0, 0, 1, 0), (0, 0, -1, 0, 0)])


def test_separated_corners_give_one_contact_along_their_gap():
    obstacle = Polygon.aabb(0.0, -1.0, 1.0, 0.0)
    gap = 0.005
    contacts = Environment([obstacle]).contacts(UNIT, [-0.5 - gap, 0.5 + gap, 0.0])
    assert_contacts(contacts, [(-gap, gap, -ROOT_HALF, ROOT_HALF, gap * math.sqrt(2.0))])


def test_corner_in_a_concave_obstacle_corner_gives_both_normals():
    ell = Polygon(np.array([[-1.0, -1.0], [3.0, -1.0], [3.0, 0.0], [0.0, 0.0], [0.0, 3.0], [-1.0, 3.0]]))
    contacts = Environment([ell]).contacts(UNIT, [0.5, 0.5, 0.0])
    assert_contacts(contacts, [(0, 0, 0, 1, 0), (0, 0, 1, 0, 0), (1, 0, 0, 1, 0), (0, 1, 1, 0, 0)])


def test_overlapping_obstacles_with_one_top_face_give_no_duplicates():
    env = Environment([Polygon.aabb(-2.0, -1.0, 1.0, 0.0), Polygon.aabb(-1.0, -1.0, 2.0, 0.0)])
    assert_contacts(env.contacts(UNIT, [0.0, 0.5, 0.0]), [(-0.5, 0, 0, 1, 0), (0.5, 0, 0, 1, 0)])


def test_obstacle_corner_under_an_object_face():
    # A box 2 wide on a pedestal 1 wide: the pedestal's corners touch the object's bottom face.
    env = Environment([Polygon.aabb(-0.5, -1.0, 0.5, 0.0)])
    wide = Polygon.box(2.0, 1.0)
    assert_contacts(env.contacts(wide, [0.0, 0.5, 0.0]), [(-0.5, 0, 0, 1, 0), (0.5, 0, 0, 1, 0)])
    assert_contacts(env.contacts(wide, [0.0, 0.51, 0.0]), [(-0.5, 0, 0, 1, 0.01), (0.5, 0, 0, 1, 0.01)])
    assert_contacts(env.contacts(wide, [0.0, 0.49, 0.0]), [(-0.5, 0, 0, 1, -0.01), (0.5, 0, 0, 1, -0.01)])


def test_t_shape_in_a_cup():
    # A non-convex object in a non-convex obstacle: the T's bar rests on the cup's rims, its stem in the slot.
    env, t = Environment([Polygon(np.array(U_CUP))]), Polygon(np.array(T_SHAPE))
    assert_contacts(env.contacts(t, [0.0, 0.0, 0.0]),
                    [(-0.5, 0, 0, 1, 0), (0.5, 0, 0, 1, 0), (-0.3, 0, 0, 1, 0), (0.3, 0, 0, 1, 0)])
    # Shifted right until the stem touches the slot's wall: the rim's inner corner sits in the T's concave corner.
    assert_contacts(env.contacts(t, [0.05, 0.0, 0.0]),
                    [(-0.45, 0, 0, 1, 0), (0.55, 0, 0, 1, 0), (-0.3, 0, 0, 1, 0), (0.3, 0, 0, 1, 0),
                     (0.3, 0, -1, 0, 0), (0.3, -0.5, -1, 0, 0)])


BLOCK_AT_THE_WALL = [Polygon.aabb(-1.0, -2.5, 3.0, 0.0), Polygon.aabb(3.0, -2.5, 4.5, 4.0)]  # P7: block side buried


def test_a_corner_past_a_buried_edge_is_inside_only_what_holds_it():
    """The box's corner just past the block's right side, which is buried in the wall, lies in the wall only: it
    touches the wall's face, not the block's top face (which ends at the wall). P7 seed 0, steps 53 and 54."""
    contacts = Environment(BLOCK_AT_THE_WALL).contacts(UNIT, [3.0038 - 0.5, 0.5 - 5e-5, 0.0])
    assert_contacts(contacts, [(2.0038, -5e-5, 0, 1, -5e-5), (3.0, 0.0, 0, 1, -5e-5), (3.0038, -5e-5, -1, 0, -0.0038),
                               (3.0038, 1.0 - 5e-5, -1, 0, -0.0038)])


@pytest.mark.parametrize("mirror", [1.0, -1.0])
def test_a_corner_with_a_buried_edge_is_no_corner_either_way_round(mirror):
    """The block's top corner at the wall is no corner of the environment whichever of its edges is buried (the
    edge arriving there with the block left of the wall, the edge leaving it when mirrored): a box corner
    diagonally past it, in the wall, gets the wall's face and no separated corner contact."""
    obstacles = [Polygon.aabb(min(mirror * x0, mirror * x1), y0, max(mirror * x0, mirror * x1), y1)
                 for x0, y0, x1, y1 in [(-1.0, -2.5, 3.0, 0.0), (3.0, -2.5, 4.5, 4.0)]]  # both counter-clockwise
    contacts = Environment(obstacles).contacts(UNIT, [mirror * 3.5038, 0.503, 0.0])
    expected = [(3.0038, 0.003, -1, 0, -0.0038), (3.0038, 1.003, -1, 0, -0.0038), (4.0038, 0.003, 1, 0, -0.4962),
                (4.0038, 1.003, 1, 0, -0.4962)]
    assert_contacts(contacts, [(mirror * px, py, mirror * nx, ny, d) for px, py, nx, ny, d in expected])


def test_an_obstacle_buried_whole_in_another_touches_nothing():
    """Every edge of a box inside the floor is covered: the box's corners sunk into both touch the floor only."""
    env = Environment([FLOOR, Polygon.aabb(-1.0, -0.8, 1.0, -0.2)])
    assert_contacts(env.contacts(UNIT, [0.0, 0.2, 0.0]), [(-0.5, -0.3, 0, 1, -0.3), (0.5, -0.3, 0, 1, -0.3)])


def test_a_vertex_inside_on_the_line_of_an_edge_past_a_reflex_corner():
    """P6's palm corner at the T's origin (pose (1.5, 1.5, -pi/2)): inside the T, on the line of its bar's lower
    edges, 0.25 from their reflex corners and from the stem's sides, it touches those edges from inside."""
    p6 = load_problem(next(path for path in PROBLEM_FILES if path.stem == "p6_inhand_t"))
    contacts = p6.environment.contacts(p6.obj, [1.5, 1.5, -math.pi / 2])
    assert_contacts(contacts, [(1.5, 2.0, 1, 0, 0), (1.0, 1.75, 0, -1, -0.25), (1.0, 1.75, 0, 1, -0.25),
                               (1.5, 1.75, 1, 0, 0), (1.5, 1.5, 1, 0, -0.25), (1.5, 1.5, 0, 1, -0.25),
                               (1.5, 1.5, 0, -1, -0.25)])


def test_contacts_turn_with_the_whole_scene():
    # Rotating the world (obstacle and object pose) rotates the contacts: no axis-aligned shortcut is taken.
    turn = np.array([0.3, -0.2, 0.7])
    cup = Polygon(se2.to_world_arrays(turn, np.array(U_CUP)))
    q = se2.compose(turn, [0.05, 0.0, 0.0])
    contacts = Environment([cup]).contacts(Polygon(np.array(T_SHAPE)), q)
    plain = Environment([Polygon(np.array(U_CUP))]).contacts(Polygon(np.array(T_SHAPE)), [0.05, 0.0, 0.0])
    expected = np.column_stack([se2.to_world_arrays(turn, plain.points), se2.rotate(turn[2], plain.normals),
                                plain.distances])
    assert_contacts(contacts, expected)


def test_far_obstacles_do_not_change_the_contacts():
    everything = Environment([Polygon.aabb(*b) for b in P7_BOXES])
    box = Polygon.box(1.0, 2.0)
    for q, near in [((-2.5, -1.5, 0.0), [0, 1]), ((0.0, 0.5, math.pi / 2), [2]), ((-2.0, -1.25, 0.0), [])]:
        alone = Environment([Polygon.aabb(*P7_BOXES[i]) for i in near])
        np.testing.assert_allclose(rows(everything.contacts(box, q)), rows(alone.contacts(box, q)), atol=1e-12)


def test_contacts_are_deterministic_and_ordered_the_same_on_every_call():
    env = Environment([P1_FLOOR, P1_WALL])
    first, second = env.contacts(UNIT, [0.5, 0.5, 0.0]), env.contacts(UNIT, [0.5, 0.5, 0.0])
    np.testing.assert_array_equal(first.points, second.points)
    np.testing.assert_array_equal(first.normals, second.normals)


def test_environment_pickles_as_its_obstacles():
    env = Environment([P1_FLOOR, P1_WALL])
    env.contacts(UNIT, [0.5, 0.5, 0.0])
    copy = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(rows(copy.contacts(UNIT, [0.5, 0.5, 0.0])), rows(env.contacts(UNIT, [0.5, 0.5, 0.0])))
    assert copy.square_clear(np.array([[0.5, -0.5]]), 0.0) == [False]


def test_no_obstacles():
    env = Environment([])
    assert len(env.contacts(UNIT, [0.0, 0.0, 0.0])) == 0
    assert env.penetration(UNIT, [0.0, 0.0, 0.0]) == 0.0
    assert env.square_clear(np.zeros((2, 2)), 0.2) == [True, True]


# --- penetration --------------------------------------------------------------------------------------------------

def test_resting_and_separated_poses_do_not_penetrate():
    env = Environment([P1_FLOOR, P1_WALL])
    assert env.penetration(UNIT, [0.5, 0.5, 0.0]) == 0.0
    assert env.penetration(UNIT, [ROOT_HALF, ROOT_HALF, -math.pi / 4]) == 0.0
    assert env.penetration(UNIT, [2.0, 2.0, 0.3]) == 0.0
    assert Environment([Polygon(np.array(U_CUP))]).penetration(Polygon(np.array(T_SHAPE)), [0.05, 0.0, 0.0]) == 0.0


def test_penetration_of_a_sunk_box():
    env = Environment([FLOOR])
    assert env.penetration(UNIT, [0.0, 0.4, 0.0]) == pytest.approx(0.1)
    assert env.penetration(UNIT, [0.0, ROOT_HALF - 0.05, math.pi / 4]) == pytest.approx(0.05)
    assert env.penetration(UNIT, [0.0, 0.5 - 0.004, 0.2]) == pytest.approx(0.004 + 0.5 * (math.cos(0.2)
                                                                                            + math.sin(0.2) - 1.0))


def test_penetration_by_an_obstacle_corner():
    # The object's vertices stay outside; the pedestal's corners are 0.03 inside the object.
    env = Environment([Polygon.aabb(-0.5, -1.0, 0.5, 0.0)])
    assert env.penetration(Polygon.box(2.0, 1.0), [0.0, 0.47, 0.0]) == pytest.approx(0.03)


def test_penetration_of_a_thin_obstacle_crossing_the_object():
    # A pole 0.02 thick cuts through the box; no vertex of either lies inside the other.
    pole = Polygon.aabb(-0.01, -5.0, 0.01, 5.0)
    depth = Environment([pole]).penetration(UNIT, [0.0, 0.0, 0.0])
    assert depth == pytest.approx(0.51) and depth > PENETRATION  # the box moved sideways off the pole


def test_penetration_of_an_obstacle_inside_the_object():
    pebble = Polygon.aabb(-0.1, -0.1, 0.1, 0.1)
    assert Environment([pebble]).penetration(UNIT, [0.0, 0.0, 0.0]) == pytest.approx(0.6)  # 0.5 + 0.1 to slip off it


def test_penetration_in_a_non_convex_cup():
    env, t = Environment([Polygon(np.array(U_CUP))]), Polygon(np.array(T_SHAPE))
    assert env.penetration(t, [0.06, 0.0, 0.0]) == pytest.approx(0.01)   # the stem 0.01 into the slot's wall
    assert env.penetration(t, [0.0, -0.02, 0.0]) == pytest.approx(0.02)  # the bar 0.02 into the rims


def test_overlap_and_gap_agree_with_shapely():
    # Random poses of the T among a cup and a floor, and of the cup around a T obstacle: the depth is positive
    # exactly when the interiors overlap; apart but within the threshold, the smallest contact distance is the gap.
    rng = np.random.default_rng(5)
    scenes = [([Polygon(np.array(U_CUP)), Polygon.aabb(-2.0, -2.5, 2.0, -1.2)], Polygon(np.array(T_SHAPE))),
              ([Polygon(np.array(T_SHAPE))], Polygon(np.array(U_CUP)))]
    near = 0
    for obstacles, obj in scenes:
        env = Environment(obstacles)
        solid = shapely.union_all([shapely.Polygon(o.vertices) for o in obstacles])
        for _ in range(300):
            q = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(-math.pi, math.pi)])
            shape = shapely.Polygon(obj.posed(q))
            if not shape.intersects(solid):  # move it to within a random gap below the threshold
                ours, theirs = nearest_points(shape, solid)
                gap = shape.distance(solid)
                q[:2] += (np.array(theirs.coords[0]) - ours.coords[0]) / gap * (gap - rng.uniform(0.0, 0.014))
                shape = shapely.Polygon(obj.posed(q))
            overlap = shapely.intersection(shape, solid).area > 1e-12
            assert (env.penetration(obj, q) > 1e-9) == overlap
            gap = shape.distance(solid)
            if not overlap and gap < CONTACT_DISTANCE:
                near += 1
                assert env.contacts(obj, q).distances.min() == pytest.approx(gap, abs=1e-9)
    assert near > 100


# --- square clearance ---------------------------------------------------------------------------------------------

def test_squares_in_a_narrow_gap():
    # A finger square beside a box in a 0.11 gap: 0.25 wide it reaches 0.015 into the neighbour, 0.2 wide it fits.
    env = Environment([Polygon.aabb(0.0, -1.0, 2.0, 1.0)])
    centre = np.array([[-0.11, 0.0]])
    assert env.square_clear(centre, 0.25) == [False]
    assert env.square_clear(centre, 0.2) == [True]
    assert env.square_clear(centre, 0.22 + 2 * FINGER_CLEARANCE - 1e-6) == [True]
    assert env.square_clear(centre, 0.22 + 2 * FINGER_CLEARANCE + 1e-6) == [False]


def test_points_collide_only_deeper_than_the_clearance():
    env = Environment([FLOOR])
    points = np.array([[0.0, 0.5], [0.0, -0.5 * FINGER_CLEARANCE], [0.0, -2.0 * FINGER_CLEARANCE], [0.0, -0.5]])
    assert env.square_clear(points, 0.0) == [True, True, False, False]


def test_squares_are_checked_one_by_one():
    env = Environment([FLOOR, Polygon.aabb(-1.0, 2.0, 1.0, 3.0)])
    centres = np.array([[0.0, 0.2], [0.0, 0.05], [0.0, 1.95], [3.0, 1.0]])
    assert env.square_clear(centres, 0.2) == [True, False, False, True]


# --- the optimised queries against the reference -------------------------------------------------------------------

def _touching_pose(rng: np.random.Generator, obj: Polygon, obstacles, spread: float) -> np.ndarray:
    """A pose that puts an object vertex on an obstacle edge, an obstacle vertex on an object edge, or an object
    vertex beside an obstacle vertex, a random signed gap (often exactly 0) off it, at a random or a flush angle
    (ends of edges and flush faces included)."""
    obstacle = obstacles[rng.integers(len(obstacles))]
    edge, side = rng.integers(len(obstacle.vertices)), rng.integers(len(obj.vertices))
    gap = rng.choice([0.0, 0.0, 1e-10, -1e-10, rng.uniform(-0.012, 0.02), rng.uniform(-spread, spread)])
    fraction = rng.choice([0.0, 1.0, rng.uniform()])
    flush = math.atan2(*-obstacle.outward_normals[edge][::-1]) - math.atan2(*obj.outward_normals[side][::-1])
    theta = rng.choice([flush, flush + math.pi / 2 * rng.integers(4), rng.uniform(-math.pi, math.pi)])
    kind = rng.integers(3)
    if kind == 0:  # an object vertex (starting edge `side`) against the obstacle edge
        local = obj.vertices[side]
        target = (obstacle.vertices[edge] + fraction * obstacle.edge_lengths[edge] * obstacle.edge_directions[edge]
                  + gap * obstacle.outward_normals[edge])
    elif kind == 1:  # an obstacle vertex (starting `edge`) against the object edge
        local = obj.vertices[side] + fraction * obj.edge_lengths[side] * obj.edge_directions[side]
        target = obstacle.vertices[edge] - gap * np.array(se2.rotate(theta, [obj.outward_normals[side]])[0])
    else:  # an object vertex within 0.02 of an obstacle vertex, in any direction
        local = obj.vertices[side]
        offset = se2.rotate(rng.uniform(-math.pi, math.pi), [(rng.uniform(0.0, 0.02), 0.0)])[0]
        target = obstacle.vertices[edge] + offset
    return np.array([*(target - se2.rotate(theta, [local])[0]), theta])


def _scenes(problem_list):
    """(name, obstacles, object, bounds) for the benchmark problems and two non-convex scenes."""
    scenes = [(p.name, p.obstacles, p.obj, p.bounds) for p in problem_list]
    bounds = np.array([[-1.5, 1.5], [-1.5, 1.5], [-math.pi, math.pi]])
    scenes.append(("T in a cup", (Polygon(np.array(U_CUP)), Polygon.aabb(-2.0, -2.5, 2.0, -1.2)),
                   Polygon(np.array(T_SHAPE)), bounds))
    scenes.append(("cup around a T", (Polygon(np.array(T_SHAPE)),), Polygon(np.array(U_CUP)), bounds))
    return scenes


def test_contacts_match_the_reference():
    from tests.geometry_reference import ReferenceEnvironment

    problem_list = [load_problem(path) for path in PROBLEM_FILES]
    rng = np.random.default_rng(11)
    touching = 0
    for name, obstacles, obj, bounds in _scenes(problem_list):
        env, reference = Environment(obstacles), ReferenceEnvironment(obstacles)
        spread = float(np.ptp(bounds[:2], axis=1).max())
        for trial in range(400):
            if trial % 4 == 0:
                q = np.array([rng.uniform(*bounds[0]), rng.uniform(*bounds[1]), rng.uniform(*bounds[2])])
            else:
                q = _touching_pose(rng, obj, obstacles, spread)
            threshold = rng.choice([CONTACT_DISTANCE, CONTACT_DISTANCE, 0.005, 0.05])
            ours, theirs = env.contacts(obj, q, threshold), reference.contacts(obj, q, threshold)
            assert len(ours) == len(theirs), (name, q, threshold)
            np.testing.assert_allclose(ours.points, theirs.points, rtol=0.0, atol=1e-12, err_msg=f"{name} {q}")
            np.testing.assert_allclose(ours.normals, theirs.normals, rtol=0.0, atol=1e-12, err_msg=f"{name} {q}")
            np.testing.assert_allclose(ours.distances, theirs.distances, rtol=0.0, atol=1e-12, err_msg=f"{name} {q}")
            touching += len(theirs) > 0
    assert touching > 0.5 * 400 * len(problem_list)


def test_square_clear_matches_shapely_on_every_square():
    """The bounding-box prefilter never changes an answer: random squares (and points) near and inside the
    obstacles of every problem against the exact test of the square (point) with the eroded obstacles."""
    rng = np.random.default_rng(5)
    checked = blocked = 0
    mixed = Environment([Polygon.aabb(-1.0, -1.0, 1.0, 0.0), Polygon(np.array([[2.0, 0.0], [3.0, 0.0], [2.0, 1.5]])),
                         Polygon(se2.to_world_arrays((0.0, 2.0, 0.5), Polygon.box(1.0, 0.6).vertices)),
                         Polygon(np.array([[-3.0, 0.0], [-2.0, 0.0], [-2.0, 1.0], [-2.5, 0.4], [-3.0, 1.0]]))])
    for name, env in [(p.name, load_problem(p).environment) for p in PROBLEM_FILES] + [("mixed", mixed)]:
        eroded = shapely.union_all([shapely.Polygon(o.vertices).buffer(-FINGER_CLEARANCE) for o in env.obstacles])
        corners = np.concatenate([o.vertices for o in env.obstacles])
        for size in (0.0, 0.15, 0.2, 0.5):
            centres = corners[rng.integers(len(corners), size=200)] + rng.uniform(-0.4, 0.4, (200, 2))
            half = size / 2.0
            shapes = (shapely.box(*(centres - half).T, *(centres + half).T) if half else shapely.points(centres))
            exact = ~shapely.intersects(eroded, shapes)
            assert env.square_clear(centres, size) == exact.tolist(), (name, size)
            checked += len(centres)
            blocked += int(np.count_nonzero(~exact))
    assert 0.2 * checked < blocked < 0.8 * checked


@pytest.mark.parametrize("width", [0.0015, 2 * FINGER_CLEARANCE, 2 * FINGER_CLEARANCE + 1e-7, 0.003, 0.0041, 0.01])
def test_square_clear_on_boxes_about_as_thin_as_the_clearance(width):
    """A box thinner than 2 clearances erodes to nothing, so no square reaches a clearance into it; thicker ones do.
    Squares and points over the box's middle agree with shapely's eroded box."""
    box = Polygon.aabb(0.0, 0.0, width, 1.0)
    env = Environment([box])
    eroded = shapely.Polygon(box.vertices).buffer(-FINGER_CLEARANCE)
    centres = np.array([[width / 2.0, 0.5], [width / 2.0, 1.0], [-0.004, 0.5], [width + 0.004, 0.2]])
    for size in (0.0, 0.01, 0.05):
        half = size / 2.0
        shapes = shapely.box(*(centres - half).T, *(centres + half).T) if half else shapely.points(centres)
        assert env.square_clear(centres, size) == (~shapely.intersects(eroded, shapes)).tolist(), size
