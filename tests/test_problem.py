"""Task-file loading and validation (cmg_ompl.problem) and the seven benchmark task files."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl.errors import ProblemError, ProblemWarning
from cmg_ompl.fingers import allowed_edges
from cmg_ompl.loader import load_problem, parse_problem
from cmg_ompl.tolerances import PENETRATION
from conftest import PROBLEM_FILES, load_benchmark

PROBLEM_NAMES = ("p1_move_pivot", "p2_pick_blade", "p3_unpacking", "p4_cliff", "p5_obstacle_course", "p6_inhand_t",
                 "p7_planar_passage")

BASE = """\
name = "base"
plane = "vertical"

[object]
box = [1.0, 1.0]
mu = 0.3

[fingers]
count = 2
mu = 0.8

[[obstacles]]
box = [-2.0, -1.0, 2.0, 0.0]

[start]
q = [0.0, 0.5, 0.0]

[goal]
q = [1.0, 0.5, 0.0]
tolerance = [0.2, 0.2, 0.2]

[bounds]
x = [-2.0, 2.0]
y = [0.0, 2.0]
"""

TABLETOP = 'plane = "tabletop"'
BOWTIE = "[[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]]"
SECOND_OBSTACLE = "[[obstacles]]\nbox = [-2.0, 1.5, 2.0, 2.0]\n"


def edited(*edits: tuple[str, str]) -> str:
    """BASE with each (old, new) replacement applied once; old must occur in the text."""
    text = BASE
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def write(tmp_path: Path, text: str) -> Path:
    """The path of a task file holding text."""
    path = tmp_path / "task.toml"
    path.write_text(text)
    return path


def load_text(tmp_path: Path, text: str):
    """The Problem loaded from a task file holding text."""
    return load_problem(write(tmp_path, text))


# (case id, TOML text, key in the message, fault text in the message)
ERROR_CASES = [
    ("toml-syntax", edited(("mu = 0.3", "mu = ")), "(toml)", "line 6"),
    ("unknown-top", edited(('plane = "vertical"', 'plane = "vertical"\ngravty = 10.0')), "gravty",
     "did you mean 'gravity'"),
    ("unknown-object", edited(("mu = 0.3", "mu = 0.3\nmuu = 0.3")), "object.muu", "did you mean 'mu'"),
    ("unknown-fingers", edited(("count = 2", "count = 2\nsizes = 0.2")), "fingers.sizes", "did you mean 'size'"),
    ("unknown-obstacle", edited(("[start]", "[[obstacles]]\nvertexes = 1\n\n[start]")), "obstacles[1].vertexes",
     "did you mean 'vertices'"),
    ("unknown-start", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.5, 0.0]\nqq = 1")), "start.qq", "unknown key"),
    ("unknown-goal", edited(("tolerance =", "tolerence =")), "goal.tolerence", "did you mean 'tolerance'"),
    ("unknown-bounds", edited(("y = [0.0, 2.0]", "y = [0.0, 2.0]\nz = [0.0, 1.0]")), "bounds.z", "unknown key"),
    ("unknown-planner", BASE + "[planner]\nmax_node = 5\n", "planner.max_node", "did you mean 'max_nodes'"),
    ("missing-name", edited(('name = "base"\n', "")), "name", "missing"),
    ("missing-plane", edited(('plane = "vertical"\n', "")), "plane", "missing"),
    ("missing-object-mu", edited(("mu = 0.3\n", "")), "object.mu", "missing"),
    ("missing-finger-count", edited(("count = 2\n", "")), "fingers.count", "missing"),
    ("missing-finger-mu", edited(("mu = 0.8\n", "")), "fingers.mu", "missing"),
    ("missing-start", edited(("[start]\nq = [0.0, 0.5, 0.0]\n", "")), "start", "missing"),
    ("missing-start-q", edited(("q = [0.0, 0.5, 0.0]\n", "")), "start.q", "missing"),
    ("missing-tolerance", edited(("tolerance = [0.2, 0.2, 0.2]\n", "")), "goal.tolerance", "missing"),
    ("missing-bounds-x", edited(("x = [-2.0, 2.0]\n", "")), "bounds.x", "missing"),
    ("bool-gravity", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = true')), "gravity",
     "expected a number, got a boolean"),
    ("bool-mu", edited(("mu = 0.3", "mu = false")), "object.mu", "expected a number, got a boolean"),
    ("string-name", edited(('name = "base"', "name = 3")), "name", "expected a string, got an integer"),
    ("float-count", edited(("count = 2", "count = 2.0")), "fingers.count", "expected an integer, got a number"),
    ("bool-count", edited(("count = 2", "count = true")), "fingers.count", "expected an integer, got a boolean"),
    ("string-q", edited(("q = [0.0, 0.5, 0.0]", 'q = "origin"')), "start.q", "expected an array, got a string"),
    ("string-q-item", edited(("q = [0.0, 0.5, 0.0]", 'q = [0.0, "a", 0.0]')), "start.q[1]", "expected a number"),
    ("obstacles-not-array", edited(('plane = "vertical"', 'plane = "vertical"\nobstacles = 3'),
                                   ("[[obstacles]]\nbox = [-2.0, -1.0, 2.0, 0.0]\n", "")),
     "obstacles", "expected an array"),
    ("object-both", edited(("box = [1.0, 1.0]", f"box = [1.0, 1.0]\nvertices = {BOWTIE}")), "object",
     "exactly one of 'box' and 'vertices' (got both)"),
    ("object-neither", edited(("box = [1.0, 1.0]\n", "")), "object",
     "exactly one of 'box' and 'vertices' (got neither)"),
    ("obstacle-both", edited(("[start]", f"{SECOND_OBSTACLE}vertices = {BOWTIE}\n\n[start]")), "obstacles[1]",
     "(got both)"),
    ("obstacle-neither", edited(("[start]", "[[obstacles]]\n\n[start]")), "obstacles[1]", "(got neither)"),
    ("self-intersecting", edited(("box = [1.0, 1.0]", f"vertices = {BOWTIE}")), "object.vertices", "intersect"),
    ("zero-area", edited(("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]")),
     "object.vertices", "polygon has zero area"),
    ("two-vertices", edited(("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0, 0.0]]")), "object.vertices",
     "at least 3 vertices"),
    ("short-vertex", edited(("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0], [1.0, 1.0]]")),
     "object.vertices[1]", "expected 2 numbers, got 1"),
    ("obstacle-self-intersecting", edited(("box = [-2.0, -1.0, 2.0, 0.0]", f"vertices = {BOWTIE}")),
     "obstacles[0].vertices", "intersect"),
    ("negative-mu", edited(("mu = 0.3", "mu = -0.1")), "object.mu", "must be in [0, 100]"),
    ("absurd-mu", edited(("mu = 0.3", "mu = 1e3")), "object.mu", "must be in [0, 100]"),
    ("negative-finger-mu", edited(("mu = 0.8", "mu = -1")), "fingers.mu", "must be in [0, 100]"),
    ("negative-support-mu", edited((('plane = "vertical"', TABLETOP)), ("mu = 0.3", "mu = 0.3\nsupport_mu = -0.5")),
     "object.support_mu", "must be in [0, 100]"),
    ("zero-force", edited(("count = 2", "count = 2\nmax_normal_force = 0")), "fingers.max_normal_force",
     "must be > 0"),
    ("negative-force", edited(("count = 2", "count = 2\nmax_normal_force = -6.0")), "fingers.max_normal_force",
     "must be > 0"),
    ("negative-size", edited(("count = 2", "count = 2\nsize = -0.2")), "fingers.size", "must be >= 0"),
    ("zero-count", edited(("count = 2", "count = 0")), "fingers.count", "must be between 1 and 32"),
    ("huge-count", edited(("count = 2", "count = 100000")), "fingers.count", "must be between 1 and 32"),
    ("huge-integer", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = 1' + "0" * 400)), "gravity",
     "must be within"),
    ("huge-number", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = 1e300')), "gravity", "must be within"),
    ("workspaces-count", edited(("count = 2", "count = 2\nworkspaces = [[-1.0, -1.0, 1.0, 1.0]]")),
     "fingers.workspaces", "one workspace per finger (2), got 1"),
    ("workspace-min-max", edited(("count = 2", "count = 2\nworkspaces = [[-1, -1, 1, 1], [1, -1, -1, 1]]")),
     "fingers.workspaces[1]", "xmin < xmax"),
    ("workspace-length", edited(("count = 2", "count = 2\nworkspaces = [[-1, -1, 1, 1], [1, -1, 2]]")),
     "fingers.workspaces[1]", "expected 4 numbers, got 3"),
    ("forbidden-out-of-range", edited(("count = 2", "count = 2\nforbidden_edges = [1, 4]")),
     "fingers.forbidden_edges[1]", "out of range"),
    ("forbidden-negative", edited(("count = 2", "count = 2\nforbidden_edges = [-1]")),
     "fingers.forbidden_edges[0]", "out of range"),
    ("forbidden-twice", edited(("count = 2", "count = 2\nforbidden_edges = [1, 1]")),
     "fingers.forbidden_edges[1]", "listed twice"),
    ("forbidden-all", edited(("count = 2", "count = 2\nforbidden_edges = [3, 2, 1, 0]")),
     "fingers.forbidden_edges", "every edge is forbidden"),
    ("forbidden-float", edited(("count = 2", "count = 2\nforbidden_edges = [1.0]")),
     "fingers.forbidden_edges[0]", "expected an integer"),
    ("start-outside-x", edited(("q = [0.0, 0.5, 0.0]", "q = [2.5, 0.5, 0.0]")), "start.q",
     "x = 2.5 is outside bounds.x = [-2, 2]"),
    ("start-outside-theta", edited(("y = [0.0, 2.0]", "y = [0.0, 2.0]\ntheta = [-1.0, 1.0]"),
                                   ("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.5, 4.0]")), "start.q",
     "theta = 4 is outside bounds.theta = [-1, 1]; widen bounds.theta to include it"),
    ("goal-outside-y", edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 3.0, 0.0]")), "goal.q", "y = 3 is outside"),
    ("goal-outside-theta", edited(("y = [0.0, 2.0]", "y = [0.0, 2.0]\ntheta = [-3.1415, 3.1415]"),
                                  ("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.5, 3.1416]")), "goal.q",
     "theta = 3.1416 is outside bounds.theta = [-3.1415, 3.1415]; widen"),
    ("goal-at-rest-in-mid-air", edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 1.5, 0.0]"),
                                       ("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2]\nat_rest = true")),
     "goal.at_rest", "no pose of the goal region comes within contact distance"),
    ("goal-at-rest-without-obstacles", edited(("[[obstacles]]\nbox = [-2.0, -1.0, 2.0, 0.0]\n", ""),
                                              ("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.5, 0.0]\nfingers = [[-0.5, 0.0], "
                                               "[0.5, 0.0]]"),
                                              ("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2]\n"
                                               "at_rest = true")),
     "goal.at_rest", "no obstacles for the object to rest on"),
    ("goal-outside-given-theta", edited(("y = [0.0, 2.0]", "y = [0.0, 2.0]\ntheta = [-1.0, 1.0]"),
                                        ("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.5, 1.5]")), "goal.q", "theta = 1.5"),
    ("empty-theta", edited(("y = [0.0, 2.0]", "y = [0.0, 2.0]\ntheta = [1.0, 1.0]")), "bounds.theta",
     "min must be < max"),
    ("bounds-min-max", edited(("x = [-2.0, 2.0]", "x = [2.0, -2.0]")), "bounds.x", "min must be < max"),
    ("bounds-length", edited(("x = [-2.0, 2.0]", "x = [-2.0, 0.0, 2.0]")), "bounds.x", "expected 2 numbers, got 3"),
    ("start-penetrates", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.3, 0.0]")), "start.q",
     "penetrates an obstacle"),
    ("start-floating", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.53, 0.0]")), "start.q",
     "the object is not at rest at the start: nothing holds it against gravity"),
    ("start-tipping", edited(("box = [-2.0, -1.0, 2.0, 0.0]", "box = [-2.0, -1.0, -0.3, 0.0]")), "start.q",
     "nothing holds it against gravity"),
    ("start-fingers-too-weak", edited(("count = 2", "count = 2\nmax_normal_force = 6.0"),
                                      ("q = [0.0, 0.5, 0.0]", "q = [0.0, 1.0, 0.0]\nfingers = [[0.5, 0.0], "
                                                              "[-0.5, 0.0]]")),
     "start.q", "its 2 start finger(s) and the environment cannot hold it"),
    ("goal-in-the-floor", edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.0, 0.0]")), "goal.q",
     "the goal region holds no pose free of penetration"),
    ("goal-at-rest-not-bool", edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2]\nat_rest = 1")),
     "goal.at_rest", "expected a boolean"),
    ("zero-tolerance", edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.0, 0.2]")), "goal.tolerance",
     "the y tolerance must be > 0"),
    ("negative-tolerance", edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, -inf]")),
     "goal.tolerance", "the theta tolerance must be > 0"),
    ("tolerance-length", edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2, 0.2]")),
     "goal.tolerance", "expected 3 numbers, got 4"),
    ("unknown-plane", edited(('plane = "vertical"', 'plane = "sideways"')), "plane", "unknown plane 'sideways'"),
    ("nan-gravity", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = nan')), "gravity", "NaN"),
    ("nan-start", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, nan, 0.0]")), "start.q[1]", "NaN"),
    ("nan-tolerance", edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, nan]")), "goal.tolerance[2]",
     "NaN"),
    ("nan-force", edited(("count = 2", "count = 2\nmax_normal_force = nan")), "fingers.max_normal_force", "NaN"),
    ("nan-vertex", edited(("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0, nan], [1.0, 1.0]]")),
     "object.vertices[1][1]", "NaN"),
    ("inf-start", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.5, inf]")), "start.q[2]", "must be finite"),
    ("inf-mu", edited(("mu = 0.3", "mu = inf")), "object.mu", "must be finite"),
    ("support-mu-vertical", edited(("mu = 0.3", "mu = 0.3\nsupport_mu = 0.5")), "object.support_mu",
     "would be ignored"),
    ("zero-gravity", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = 0')), "gravity", "must be > 0"),
    ("negative-gravity", edited(('plane = "vertical"', 'plane = "vertical"\ngravity = -10.0')), "gravity",
     "must be > 0"),
    ("zero-max-nodes", BASE + "[planner]\nmax_nodes = 0\n", "planner.max_nodes", "must be >= 1"),
    ("float-max-nodes", BASE + "[planner]\nmax_nodes = 200.0\n", "planner.max_nodes", "expected an integer"),
    ("zero-time-limit", BASE + "[planner]\ntime_limit = 0\n", "planner.time_limit", "must be > 0"),
    ("negative-time-limit", BASE + "[planner]\ntime_limit = -1.5\n", "planner.time_limit", "must be > 0"),
    ("start-length", edited(("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.5]")), "start.q", "expected 3 numbers, got 2"),
    ("object-box-length", edited(("box = [1.0, 1.0]", "box = [1.0, 1.0, 1.0]")), "object.box",
     "expected 2 numbers, got 3"),
    ("object-box-size", edited(("box = [1.0, 1.0]", "box = [1.0, 0.0]")), "object.box", "must be > 0"),
    ("obstacle-box-length", edited(("box = [-2.0, -1.0, 2.0, 0.0]", "box = [-2.0, -1.0, 2.0]")),
     "obstacles[0].box", "expected 4 numbers, got 3"),
    ("obstacle-box-min-max", edited(("box = [-2.0, -1.0, 2.0, 0.0]", "box = [-2.0, 0.0, 2.0, -1.0]")),
     "obstacles[0].box", "ymin < ymax"),
]


@pytest.mark.parametrize(("text", "key", "fault"), [case[1:] for case in ERROR_CASES],
                         ids=[case[0] for case in ERROR_CASES])
def test_error_names_file_key_and_fault(tmp_path, text, key, fault):
    path = write(tmp_path, text)
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert fault in message, message


def test_missing_file_is_reported(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ProblemError, match=r"absent\.toml: \(file\): cannot read: No such file"):
        load_problem(path)


def test_non_utf8_file_is_reported(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(ProblemError, match=r"latin\.toml: \(file\): not UTF-8"):
        load_problem(path)


def test_parse_problem_rejects_a_non_table():
    with pytest.raises(ProblemError, match=r"^mem: \(top level\): expected a table, got an array$"):
        parse_problem([1, 2], "mem")


def test_base_problem_defaults(tmp_path):
    path = write(tmp_path, BASE)
    problem = load_problem(path)
    assert problem.name == "base"
    assert problem.description == ""
    assert problem.plane == "vertical"
    assert problem.gravity == 10.0
    assert problem.mu == 0.3
    assert problem.support_mu == 0.0
    assert problem.fingers.count == 2
    assert problem.fingers.mu == 0.8
    assert problem.fingers.max_normal_force == math.inf
    assert problem.fingers.size == 0.0
    assert problem.fingers.forbidden_edges == ()
    assert problem.fingers.workspaces is None
    assert len(problem.obstacles) == 1
    np.testing.assert_array_equal(problem.start, [0.0, 0.5, 0.0])
    np.testing.assert_array_equal(problem.goal, [1.0, 0.5, 0.0])
    np.testing.assert_array_equal(problem.goal_tolerance, [0.2, 0.2, 0.2])
    np.testing.assert_array_equal(problem.bounds, [[-2.0, 2.0], [0.0, 2.0], [-math.pi, math.pi]])
    assert problem.max_nodes is None
    assert problem.time_limit is None
    assert problem.source == str(path)
    assert allowed_edges(problem).tolist() == [0, 1, 2, 3]


def test_arrays_are_read_only(tmp_path):
    problem = load_text(tmp_path, BASE)
    for array in (problem.start, problem.goal, problem.goal_tolerance, problem.bounds):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_all_optional_keys_are_read(tmp_path):
    text = edited(
        ('plane = "vertical"', 'description = "all keys"\nplane = "vertical"\ngravity = 5'),
        ("count = 2", "count = 2\nmax_normal_force = inf\nsize = 0.2\nforbidden_edges = [3, 1]\n"
                      "workspaces = [[-2, -1, 0, 2], [0, -1, 2, 2]]"),
        ("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, inf, 0.5]"),
        ("y = [0.0, 2.0]", "y = [0.0, 2.0]\ntheta = [-7, 7]"),
    ) + "[planner]\nmax_nodes = 50\ntime_limit = 2\n"
    problem = load_text(tmp_path, text)
    assert problem.description == "all keys"
    assert problem.gravity == 5.0
    assert problem.fingers.max_normal_force == math.inf
    assert problem.fingers.size == 0.2
    assert problem.fingers.forbidden_edges == (1, 3)
    assert problem.fingers.workspaces == ((-2.0, -1.0, 0.0, 2.0), (0.0, -1.0, 2.0, 2.0))
    assert allowed_edges(problem).tolist() == [0, 2]
    np.testing.assert_array_equal(problem.goal_tolerance, [0.2, math.inf, 0.5])
    np.testing.assert_array_equal(problem.bounds[2], [-7.0, 7.0])
    assert problem.max_nodes == 50
    assert problem.time_limit == 2.0


def test_tabletop_defaults_support_mu_and_allows_no_obstacles(tmp_path):
    text = edited(('plane = "vertical"', TABLETOP), ("[[obstacles]]\nbox = [-2.0, -1.0, 2.0, 0.0]\n", ""))
    problem = load_text(tmp_path, text)
    assert problem.plane == "tabletop"
    assert problem.support_mu == 0.5
    assert problem.obstacles == ()


@pytest.mark.parametrize("vertices", [
    "[[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]",
    "[[-0.5, 0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, -0.5]]",
    "[[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [0.0, 0.0], [-0.5, 0.5]]",
], ids=["ccw", "cw", "non-convex"])
def test_object_vertices_are_kept_as_given(tmp_path, vertices):
    problem = load_text(tmp_path, edited(("box = [1.0, 1.0]", f"vertices = {vertices}")))
    np.testing.assert_array_equal(problem.obj.vertices, json.loads(vertices))


def test_box_vertex_order_and_edge_numbering(tmp_path):
    problem = load_text(tmp_path, edited(("box = [1.0, 1.0]", "box = [2.0, 0.4]"),
                                         ("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.2, 0.0]")))
    vertices = np.asarray(problem.obj.vertices)
    np.testing.assert_array_equal(vertices, [[-1.0, -0.2], [1.0, -0.2], [1.0, 0.2], [-1.0, 0.2]])
    midpoints = (vertices + np.roll(vertices, -1, axis=0)) / 2.0
    np.testing.assert_array_equal(midpoints, [[0.0, -0.2], [1.0, 0.0], [0.0, 0.2], [-1.0, 0.0]])


def test_goal_distance_is_the_ellipse_norm(tmp_path):
    problem = load_text(tmp_path, edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.4, 0.5]")))
    goal = np.array(problem.goal)
    assert problem.goal_distance(goal) == 0.0
    assert problem.goal_distance(goal + [0.1, 0.0, 0.0]) == pytest.approx(0.5)
    assert problem.goal_distance(goal + [0.12, 0.16, 0.0]) == pytest.approx(math.hypot(0.6, 0.4))
    assert problem.goal_distance(goal + [0.0, 0.0, -0.25]) == pytest.approx(0.5)
    assert problem.in_goal(goal + [0.0, 0.4 - 1e-9, 0.0])
    assert not problem.in_goal(goal + [0.0, 0.4 + 1e-9, 0.0])
    assert not problem.in_goal(goal + [0.15, 0.3, 0.0])
    poses = goal + np.array([[0.1, 0.0, 0.0], [0.12, 0.16, 0.0], [0.0, 0.0, -0.25], [0.15, 0.3, 0.0]])
    stacked = problem.goal_distance(poses.reshape(2, 2, 3))
    assert stacked.shape == (2, 2)
    np.testing.assert_allclose(stacked.ravel(), [problem.goal_distance(q) for q in poses], rtol=0, atol=0)
    assert problem.in_goal(poses).tolist() == [True, True, True, False]


def test_goal_distance_wraps_the_angle(tmp_path):
    problem = load_text(tmp_path, edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.5, 3.0]")))
    near = np.array([1.0, 0.5, 3.0 + 0.1 - 2.0 * math.pi])
    assert problem.goal_distance(near) == pytest.approx(0.5)
    assert problem.in_goal(near)
    assert problem.in_goal(np.array([1.0, 0.5, 3.0 + 2.0 * math.pi]))


def test_a_free_axis_is_ignored(tmp_path):
    problem = load_text(tmp_path, edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, inf]")))
    assert problem.goal_distance([1.0, 0.5, 2.5]) == 0.0
    assert problem.in_goal([1.1, 0.5, -3.0])
    assert problem.goal_distance([1.0, 0.6, 1.0]) == pytest.approx(0.5)


def test_goal_for_takes_the_free_axes_from_the_pose(tmp_path):
    free_theta = load_text(tmp_path, edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, inf]")))
    np.testing.assert_array_equal(free_theta.goal_for([3.0, 2.0, 1.5]), [1.0, 0.5, 1.5])
    poses = np.array([[[3.0, 2.0, 1.5], [0.0, 0.0, -2.0]]])
    np.testing.assert_array_equal(free_theta.goal_for(poses), [[[1.0, 0.5, 1.5], [1.0, 0.5, -2.0]]])
    assert free_theta.goal_distance(free_theta.goal_for(poses)).tolist() == [[0.0, 0.0]]
    bounded = load_text(tmp_path, BASE)
    np.testing.assert_array_equal(bounded.goal_for([3.0, 2.0, 1.5]), bounded.goal)


def test_load_accepts_str_and_path(tmp_path):
    path = write(tmp_path, BASE)
    assert load_problem(str(path)).source == load_problem(path).source == str(path)


def test_exactly_the_seven_benchmark_files_exist():
    assert [path.stem for path in PROBLEM_FILES] == sorted(PROBLEM_NAMES)


@pytest.mark.parametrize("name", PROBLEM_NAMES)
def test_benchmark_loads_with_a_clear_start_and_reachable_goal(name):
    problem = load_benchmark(name)
    assert problem.name == name
    assert problem.description
    assert problem.environment.penetration(problem.obj, problem.start) <= PENETRATION
    assert np.all(problem.bounds[:, 0] <= problem.goal) and np.all(problem.goal <= problem.bounds[:, 1])
    assert problem.in_goal(problem.goal)
    assert not problem.in_goal(problem.start)
    assert problem.max_nodes == (1000 if name == "p6_inhand_t" else 200)


@pytest.mark.parametrize("name", ["p1_move_pivot", "p5_obstacle_course"])
def test_two_fingers_cannot_lift_the_block(name):
    problem = load_benchmark(name)
    fingers = problem.fingers
    assert problem.plane == "vertical"
    assert fingers.count == 2
    assert fingers.count * fingers.mu * fingers.max_normal_force < problem.gravity


def test_unpacking_fingers_do_not_fit_into_the_gaps():
    problem = load_benchmark("p3_unpacking")
    vertices = np.asarray(problem.obj.vertices) + problem.start[:2]
    heights = np.linspace(vertices[1, 1], vertices[2, 1], 21)
    right_side = np.column_stack([np.full_like(heights, vertices[1, 0]), heights])
    left_side = np.column_stack([np.full_like(heights, vertices[0, 0]), heights])
    for side in (right_side, left_side):
        assert not np.any(problem.environment.square_clear(side, problem.fingers.size))


def test_blade_fingers_touch_only_the_long_faces():
    assert allowed_edges(load_benchmark("p2_pick_blade")).tolist() == [0, 2]


def test_inhand_fingers_own_half_the_hand_each():
    problem = load_benchmark("p6_inhand_t")
    assert problem.fingers.workspaces == ((-1.5, -1.5, 0.0, 1.5), (0.0, -1.5, 1.5, 1.5))
    assert len(problem.obj.vertices) == 8
    assert problem.mu == problem.fingers.mu == 0.8


@pytest.mark.parametrize(("name", "plane"), [("p4_cliff", "vertical"), ("p7_planar_passage", "tabletop")])
def test_single_finger_problems(name, plane):
    problem = load_benchmark(name)
    assert problem.plane == plane
    assert problem.fingers.count == 1
    assert problem.fingers.size == 0.15


def test_goal_inside_a_wall_is_accepted_when_its_tolerance_reaches_a_free_pose(tmp_path):
    # the nominal goal sinks 0.3 into the floor; the free y axis (and a generous y tolerance) reach above it
    for tolerance in ("[0.2, inf, 0.2]", "[0.2, 0.6, 0.2]"):
        problem = load_text(tmp_path, edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.2, 0.0]"),
                                             ("tolerance = [0.2, 0.2, 0.2]", f"tolerance = {tolerance}")))
        assert problem.environment.penetration(problem.obj, problem.goal) > PENETRATION


def test_tabletop_start_is_at_rest_anywhere(tmp_path):
    problem = load_text(tmp_path, edited(('plane = "vertical"', TABLETOP),
                                         ("q = [0.0, 0.5, 0.0]", "q = [0.0, 1.2, 0.0]")))
    assert problem.plane == "tabletop"


def test_goal_at_rest_is_read(tmp_path):
    assert not load_text(tmp_path, BASE).goal_at_rest
    text = edited(("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2]\nat_rest = true"))
    assert load_text(tmp_path, text).goal_at_rest


@pytest.mark.parametrize("bounds, written, wrapped", [
    ("", 3.1416, 3.1416 - 2.0 * math.pi),                          # the README's 3.1416 under the default bounds
    ("", -7.0, -7.0 + 2.0 * math.pi),
    ("theta = [0.0, 6.2832]", -1.0, 2.0 * math.pi - 1.0),
    ("theta = [-3.1416, 3.1416]", 3.1416, 3.1416),                   # inside: as written
])
def test_an_angle_outside_bounds_of_a_full_turn_is_wrapped_into_them(tmp_path, bounds, written, wrapped):
    text = edited(("y = [0.0, 2.0]", f"y = [0.0, 2.0]\n{bounds}"),
                  ("q = [0.0, 0.5, 0.0]", f"q = [0.0, 0.5, {4.0 * math.pi!r}]"),
                  ("q = [1.0, 0.5, 0.0]", f"q = [1.0, 0.5, {written!r}]"))
    problem = load_text(tmp_path, text)
    low, high = problem.bounds[2]
    assert problem.goal[2] == pytest.approx(wrapped, abs=1e-12) and low <= problem.goal[2] <= high
    assert low <= problem.start[2] <= high
    assert math.cos(problem.start[2]) == pytest.approx(1.0)        # the start written as two full turns


def test_the_readmes_task_example_writes_angles_the_schema_takes(tmp_path):
    import re
    import tomllib

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    example = tomllib.loads(re.search(r"```toml\n(.*?)```", readme, re.S).group(1))
    theta_bounds = example["bounds"]["theta"]
    assert theta_bounds[1] - theta_bounds[0] >= 2.0 * math.pi       # a full turn: every angle wraps into it
    for angle in (*theta_bounds, example["goal"]["q"][2]):           # under the default bounds too
        problem = load_text(tmp_path, edited(("q = [1.0, 0.5, 0.0]", f"q = [1.0, 0.5, {angle!r}]")))
        assert -math.pi <= problem.goal[2] <= math.pi


def test_a_goal_at_rest_that_can_touch_the_environment_is_accepted(tmp_path):
    # the nominal goal floats 0.3 above the floor, but the y tolerance of 0.4 reaches down to it
    text = edited(("q = [1.0, 0.5, 0.0]", "q = [1.0, 0.8, 0.0]"),
                  ("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.4, 0.2]\nat_rest = true"))
    assert load_text(tmp_path, text).goal_at_rest


def test_an_origin_far_from_the_centroid_warns_and_loads(tmp_path):
    corner = edited(("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]"),
                    ("q = [0.0, 0.5, 0.0]", "q = [0.0, 0.0, 0.0]"), ("q = [1.0, 0.5, 0.0]", "q = [0.5, 0.0, 0.0]"))
    with pytest.warns(ProblemWarning, match=r"task\.toml: object: the object's origin, its centre of mass, is 0\.707 "
                                            r"from the polygon's centroid \(0\.5, 0\.5\)"):
        problem = load_text(tmp_path, corner)
    assert problem.obj.vertices[0].tolist() == [0.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_text(tmp_path, BASE)
