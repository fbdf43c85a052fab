"""CMGPlanner under OMPL's SimpleSetup, the goal region, OMPL's own planners on the same setup, and Search.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
"""

from __future__ import annotations

import dataclasses
import math
import re
import time

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og

from cmg_ompl.api import plan
from cmg_ompl.export import search_trajectory
from cmg_ompl.extender import node_modes, turn_targets
from cmg_ompl.fingers import Finger
from cmg_ompl.integrate import steered_twist
from cmg_ompl.planner import CMGPlanner
from cmg_ompl.problem import Problem
from cmg_ompl.search import RandomTreeSearch, Search
from cmg_ompl.settings import Settings
from cmg_ompl.setup import EllipseGoal, PoseProjection, make_setup, pose_of
from cmg_ompl.tree import Node
from conftest import load_benchmark, timeless

SOLVE_TIME = 20.0          # P1 and P2 solve in well under a second; this is only a safety net


def setup_with_planner(problem: Problem, **params):
    """A fresh SimpleSetup with a CMGPlanner set on it."""
    ss = make_setup(problem)
    planner = CMGPlanner(ss.getSpaceInformation(), problem, **params)
    ss.setPlanner(planner)
    return ss, planner


def path_poses(ss) -> list[np.ndarray]:
    """The solution path's poses, copied out while the path is alive."""
    path = ss.getSolutionPath()
    return [pose_of(path.getState(i)) for i in range(path.getStateCount())]


def tree_poses(planner: CMGPlanner) -> list[tuple[float, ...]]:
    return [tuple(node.q) for node in planner.tree]


# -- solving through SimpleSetup -------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_solves_p1_through_simple_setup(p1, seed):
    ss, planner = setup_with_planner(p1, seed=seed)
    status = ss.solve(SOLVE_TIME)

    assert status == ob.PlannerStatus.EXACT_SOLUTION
    assert str(status) == "Exact solution"
    assert ss.haveSolutionPath() and ss.haveExactSolutionPath()
    assert ss.getSolutionPlannerName() == "CMG"
    poses = path_poses(ss)
    np.testing.assert_allclose(poses[0], p1.start)
    assert p1.in_goal(poses[-1])
    assert ss.getGoal().isSatisfied(ss.getSolutionPath().getState(len(poses) - 1))
    si = ss.getSpaceInformation()
    path = ss.getSolutionPath()
    assert all(si.isValid(path.getState(i)) for i in range(path.getStateCount()))

    trajectory = planner.trajectory()
    assert trajectory.solved
    assert trajectory.seed == seed
    np.testing.assert_allclose(trajectory.steps[0].q, p1.start)
    assert p1.in_goal(trajectory.steps[-1].q)
    assert len(trajectory.steps) == len(poses)
    assert planner.last_error is None


def test_trajectory_before_solve_raises(p1):
    _, planner = setup_with_planner(p1)
    assert planner.tree == []
    with pytest.raises(RuntimeError):
        planner.trajectory()


# -- determinism -----------------------------------------------------------------------------------------------


def test_same_seed_gives_identical_trajectory(p1):
    first = setup_with_planner(p1, seed=3)
    first[0].solve(SOLVE_TIME)
    second = setup_with_planner(p1, seed=3)
    second[0].solve(SOLVE_TIME)

    assert timeless(first[1].trajectory().to_json()) == timeless(second[1].trajectory().to_json())
    assert tree_poses(first[1]) == tree_poses(second[1])


def test_different_seeds_give_different_trees(p1):
    trees = []
    for seed in (0, 1):
        ss, planner = setup_with_planner(p1, seed=seed)
        ss.solve(SOLVE_TIME)
        trees.append(tree_poses(planner))
    assert trees[0] != trees[1]


# -- termination -----------------------------------------------------------------------------------------------


def test_tiny_time_limit_times_out_quickly(p5):
    ss, planner = setup_with_planner(p5, seed=0)
    started = time.perf_counter()
    status = ss.solve(1e-4)
    elapsed = time.perf_counter() - started

    assert status in (ob.PlannerStatus.TIMEOUT, ob.PlannerStatus.APPROXIMATE_SOLUTION)
    assert status != ob.PlannerStatus.EXACT_SOLUTION
    assert elapsed < 2.0
    assert not planner.trajectory().solved


def test_time_limit_is_honoured(p5):
    # inside the floor (top y = 1): every pose within the goal's y tolerance 0.447 penetrates it by more than 0.5
    unreachable = dataclasses.replace(p5, goal=np.array([2.5, 0.0, 0.0]))
    ss, planner = setup_with_planner(unreachable, seed=0)
    started = time.perf_counter()
    status = ss.solve(0.3)
    elapsed = time.perf_counter() - started

    assert status != ob.PlannerStatus.EXACT_SOLUTION
    assert elapsed < 3.0
    assert len(planner.tree) >= 1


def test_node_cap_gives_an_unsolved_trajectory(p3):
    ss, planner = setup_with_planner(p3, seed=0, max_nodes=1, restarts=False)
    status = ss.solve(SOLVE_TIME)

    assert status in (ob.PlannerStatus.APPROXIMATE_SOLUTION, ob.PlannerStatus.TIMEOUT)
    assert planner.search.extensions == 1
    trajectory = planner.trajectory()
    assert not trajectory.solved
    np.testing.assert_allclose(trajectory.steps[0].q, p3.start)


def test_plan_names_the_limit_that_stopped_it(p1, p3, p5):
    assert plan(p1, seed=0, time_limit=SOLVE_TIME).stopped_by is None
    assert plan(p3, seed=0, time_limit=SOLVE_TIME, max_nodes=1, restarts=False).stopped_by == "max_nodes"
    unreachable = dataclasses.replace(p5, goal=np.array([2.5, 0.0, 0.0]))  # inside the floor, as above
    assert plan(unreachable, seed=0, time_limit=0.2).stopped_by == "time_limit"


# -- OMPL's planners on the same setup ------------------------------------------------------------------------


def test_ompl_planners_run_on_the_same_setup(p1):
    ss, planner = setup_with_planner(p1, seed=0)
    assert ss.solve(SOLVE_TIME) == ob.PlannerStatus.EXACT_SOLUTION
    si = ss.getSpaceInformation()
    for make in (og.RRT, og.RRTConnect, og.KPIECE1):
        ss.clear()
        ss.setPlanner(make(si))
        status = ss.solve(0.2)
        assert isinstance(status, ob.PlannerStatus)
        assert str(status)


def test_pose_projection_is_the_default_projection(p1):
    ss = make_setup(p1)
    ss.setPlanner(og.KPIECE1(ss.getSpaceInformation()))
    ss.setup()
    projection = ss.getStateSpace().getDefaultProjection()
    assert isinstance(projection, PoseProjection)
    assert projection.getDimension() == 3
    state = ss.getSpaceInformation().allocState()
    state.setX(1.0)
    state.setY(2.0)
    state.setYaw(0.5)
    out = np.zeros(3)
    projection.project(state, out)
    np.testing.assert_allclose(out, [1.0, 2.0, 0.5 * projection.w_r])


# -- errors, resuming, clearing ------------------------------------------------------------------------------


def test_planner_error_becomes_crash(p1, monkeypatch):
    def broken_run(self, should_stop=lambda: False):
        raise RuntimeError("boom")

    monkeypatch.setattr(Search, "run", broken_run)
    ss, planner = setup_with_planner(p1, seed=0)
    status = ss.solve(SOLVE_TIME)

    assert status == ob.PlannerStatus.CRASH
    assert planner.last_error is not None and "boom" in planner.last_error


@pytest.mark.parametrize("name, value, message", [("goal_bias", 2.0, "goal_bias"),
                                                   ("w_r", 2.0, "w_r = 2.0 differs from the SE(2) space's")])
def test_bad_parameter_set_after_construction_is_refused(p1, name, value, message):
    ss, planner = setup_with_planner(p1, seed=0)
    before = planner.settings()
    with pytest.raises(ValueError, match=re.escape(message)):
        setattr(planner, name, value)
    assert planner.settings() == before
    assert ss.solve(SOLVE_TIME) == ob.PlannerStatus.EXACT_SOLUTION


def test_second_solve_continues_the_tree(p3):
    ss, planner = setup_with_planner(p3, seed=0, max_nodes=1, restarts=False)
    ss.solve(SOLVE_TIME)
    first = tree_poses(planner)
    ss.solve(SOLVE_TIME)               # the node cap is reached: nothing to add
    assert tree_poses(planner) == first

    planner.max_nodes = 4
    ss.solve(SOLVE_TIME)
    grown = tree_poses(planner)
    assert len(grown) > len(first)
    assert grown[:len(first)] == first
    assert planner.search.extensions == 4


def test_a_resumed_solve_takes_the_new_settings(p3):
    """Parameters set between solves reach the search (the world's QP backend its solver); a w_r the space does not
    share is refused, as at construction."""
    ss, planner = setup_with_planner(p3, seed=0, max_nodes=1, restarts=False)
    ss.solve(SOLVE_TIME)
    assert planner.search.extender.world.solver == "daqp"
    planner.solver, planner.max_nodes = "quadprog", 2
    ss.solve(SOLVE_TIME)
    assert planner.search.extender.world.solver == "quadprog"
    assert planner.search.extensions == 2
    with pytest.raises(ValueError, match="differs from the SE\\(2\\) space's rotation weight"):
        planner.w_r = 2.0


def test_solved_tree_stays_on_second_solve(p1):
    ss, planner = setup_with_planner(p1, seed=0)
    ss.solve(SOLVE_TIME)
    before = tree_poses(planner)
    assert ss.solve(SOLVE_TIME) == ob.PlannerStatus.EXACT_SOLUTION
    assert tree_poses(planner) == before


def test_clear_starts_over(p1):
    ss, planner = setup_with_planner(p1, seed=0)
    ss.solve(SOLVE_TIME)
    first = timeless(planner.trajectory().to_json())
    ss.clear()
    assert planner.tree == []
    assert planner.search is None
    assert not ss.haveSolutionPath()

    assert ss.solve(SOLVE_TIME) == ob.PlannerStatus.EXACT_SOLUTION
    assert timeless(planner.trajectory().to_json()) == first


# -- parameters ----------------------------------------------------------------------------------------------


def test_settings_lists_the_parameters(p1):
    _, planner = setup_with_planner(p1, seed=5, goal_bias=0.5, h=0.1)
    settings = dataclasses.asdict(planner.settings())
    expected = {"seed", "goal_bias", "goal_expansion", "w_r", "h", "max_nodes", "max_steps_factor",
                "relocation_attempts", "waypoints", "solver"}
    assert expected <= set(settings)
    assert settings["seed"] == 5
    assert settings["goal_bias"] == 0.5
    assert settings["h"] == 0.1
    assert settings["max_nodes"] == p1.max_nodes
    before = planner.settings()
    planner.h = 0.3
    assert planner.h == 0.3 and planner.settings() == dataclasses.replace(before, h=0.3)


def test_unknown_parameter_raises(p1):
    ss = make_setup(p1)
    with pytest.raises(ValueError, match="frobnicate"):
        CMGPlanner(ss.getSpaceInformation(), p1, frobnicate=1)


@pytest.mark.parametrize("params", [{"goal_bias": 2.0}, {"goal_bias": -0.1}, {"h": 0.0}, {"max_nodes": 0},
                                    {"w_r": math.nan}, {"goal_expansion": "random"}, {"min_tracking": 1.5},
                                    {"min_tracking": -2.0}, {"w_r": 50.0}, {"seed": -1}, {"max_nodes": 2.5}])
def test_out_of_range_parameter_raises(p1, params):
    ss = make_setup(p1)
    with pytest.raises(ValueError, match=next(iter(params))):
        CMGPlanner(ss.getSpaceInformation(), p1, **params)


def test_a_space_of_another_rotation_weight_is_refused(p1):
    with pytest.raises(ValueError, match=r"w_r = 3\.0 differs from the SE\(2\) space's rotation weight 1\.0"):
        CMGPlanner(make_setup(p1).getSpaceInformation(), p1, w_r=3.0)
    ss = make_setup(p1, w_r=3.0)
    assert CMGPlanner(ss.getSpaceInformation(), p1, w_r=3.0).w_r == 3.0
    with pytest.raises(ValueError, match="w_r = 1.0 differs"):
        CMGPlanner(ss.getSpaceInformation(), p1)


def test_plan_weights_the_space_and_the_search_alike(p1):
    result = plan(p1, w_r=3.0, max_nodes=10)
    assert result.settings["w_r"] == 3.0


# -- planner data ------------------------------------------------------------------------------------------


def test_planner_data_mirrors_the_tree(p1):
    ss, planner = setup_with_planner(p1, seed=0)
    ss.solve(SOLVE_TIME)
    data = planner.planner_data()

    assert isinstance(data, ob.PlannerData)
    assert data.numVertices() == len(planner.tree)
    assert data.numEdges() == len(planner.tree) - 1
    assert data.numStartVertices() == 1
    assert data.numGoalVertices() == 1
    for i, node in enumerate(planner.tree):
        np.testing.assert_allclose(pose_of(data.getVertex(i).getState()), node.q)
        if node.parent is not None:
            assert data.edgeExists(node.parent, i)
    assert "printGraphML" in dir(data)
    graphml = data.printGraphML()
    assert isinstance(graphml, str) and "graphml" in graphml


# -- the goal region ---------------------------------------------------------------------------------------


def test_goal_distance_is_zero_inside_positive_outside(p1):
    ss = make_setup(p1)
    goal = ss.getGoal()
    assert isinstance(goal, EllipseGoal)
    state = ss.getSpaceInformation().allocState()

    for q in (p1.goal, np.asarray(p1.goal) + 0.5 * np.asarray(p1.goal_tolerance) * [1, 0, 0]):
        state.setX(float(q[0]))
        state.setY(float(q[1]))
        state.setYaw(float(q[2]))
        assert goal.distanceGoal(state) == 0.0
        assert goal.isSatisfied(state)

    state.setX(3.0)
    state.setY(0.5)
    state.setYaw(0.0)
    assert goal.distanceGoal(state) > 0.0
    assert not goal.isSatisfied(state)
    assert goal.distanceGoal(state) == pytest.approx(p1.goal_distance([3.0, 0.5, 0.0]) - 1.0)


def test_sampled_goals_are_in_the_goal_and_the_bounds(p1):
    ss = make_setup(p1)
    goal = ss.getGoal()
    si = ss.getSpaceInformation()
    state = si.allocState()
    assert goal.maxSampleCount() > 0
    for _ in range(200):
        goal.sampleGoal(state)
        q = pose_of(state)
        assert p1.in_goal(q)
        assert goal.distanceGoal(state) == 0.0
        assert si.satisfiesBounds(state)
        assert np.all(q >= p1.bounds[:, 0]) and np.all(q <= p1.bounds[:, 1])


# -- the search without OMPL -------------------------------------------------------------------------------


def test_search_solves_p2_with_finger_relocations(p2):
    search = Search(p2, Settings(seed=0))
    assert search.run()
    assert search.solved
    trajectory = search_trajectory(search)
    assert trajectory.solved
    np.testing.assert_allclose(trajectory.steps[0].q, p2.start)
    assert p2.in_goal(trajectory.steps[-1].q)
    relocations = [k for k, (a, b) in enumerate(zip(trajectory.steps, trajectory.steps[1:]))
                   if a.q == b.q and a.finger_key() != b.finger_key()]
    assert relocations
    assert trajectory.finger_relocations == len(relocations)
    assert trajectory.path_nodes == len(search.tree.path_indices())


def spy_on_extend(search: Search) -> list[tuple[int, np.ndarray]]:
    """Replace search.extend by a recorder of (node index, q_rand); the tree does not grow."""
    asked = []
    search.extend = lambda index, q_rand, mode, should_stop=None: asked.append((index, np.array(q_rand)))
    return asked


def test_goal_samples_keep_the_free_theta_of_the_node(p5):
    start = np.array([-2.5, 1.5, math.pi / 2])    # P5's goal leaves theta free; the square fits there turned too
    search = Search(p5, Settings(seed=0, goal_bias=1.0), start=start)
    asked = spy_on_extend(search)
    search.run(should_stop=lambda: len(asked) > 0)
    np.testing.assert_array_equal(asked[0][1], [*p5.goal[:2], math.pi / 2])


def test_nearest_goal_expansion_measures_to_the_goal_region(p5):
    """Node 1 is farther from the goal's nominal pose (theta 0) than node 0 but nearer its region (theta free)."""
    search = Search(p5, Settings(seed=0, goal_bias=1.0, goal_expansion="nearest"), start=np.array([0.0, 1.5, 0.0]))
    q = np.array([1.5, 1.5, math.pi / 2])
    search.tree.add(Node(q, search.tree.nodes[0].fingers, search.extender.world.contacts(q), parent=0))
    asked = spy_on_extend(search)
    search.run(should_stop=lambda: len(asked) > 0)
    assert asked[0][0] == 1
    np.testing.assert_array_equal(asked[0][1], [*p5.goal[:2], math.pi / 2])


def test_algorithm_2_steers_every_node_to_its_own_goal_point(p5):
    search = RandomTreeSearch(p5, Settings(seed=0, goal_bias=1.0), start=np.array([0.0, 3.0, 0.0]))
    for q in ([1.0, 3.0, math.pi / 2], [-1.0, 3.0, -math.pi / 2]):  # in the air, like the start: one mode each
        q = np.array(q)
        search.tree.add(Node(q, search.tree.nodes[0].fingers, search.extender.world.contacts(q), parent=0))
    asked = spy_on_extend(search)
    search.run(should_stop=lambda: len(asked) >= 3)
    assert {index for index, _ in asked} == {0, 1, 2}
    for index, q_rand in asked:
        np.testing.assert_array_equal(q_rand, [*p5.goal[:2], search.tree.nodes[index].q[2]])


def test_relocation_is_skipped_only_where_no_fingers_can_move_the_object(p1, p3):
    rng = np.random.default_rng(3)
    skipped = 0
    p7 = load_benchmark("p7")   # on the table, through min_tracking
    for problem in (p1, p3, p7):
        search = Search(problem, Settings(seed=0, max_nodes=40))
        search.run()
        probe = Search(problem, Settings(seed=1, relocation_attempts=40))
        probe.extender.fingers_can_move = lambda node, mode, targets: True
        bounds = np.asarray(problem.bounds)
        for index, node in enumerate(search.tree.nodes):
            q_rand = rng.uniform(bounds[:, 0], bounds[:, 1])
            for mode in node_modes(node):
                targets = turn_targets(node.q, q_rand)
                if not search.extender.fingers_can_move(node, mode, targets):
                    skipped += 1
                    assert probe.extender.change_fingers(node, mode, targets) is None
    assert skipped > 10


def test_fingers_that_push_the_object_astray_are_relocated():
    """P7's block free on the table, the finger pushing at the middle of its right side, asked to move along its long
    axis: the finger's friction cone lets it only push up and left while turning the block (cos 0.47 with the
    asked motion), so with min_tracking 0.9 the fingers are changed and the first step follows the asked motion."""
    problem = load_benchmark("p7")
    pusher = (Finger(0, 1, (0.5, 0.0), (-1.0, 0.0)),)
    target = np.array([-2.0, -0.5, 0.0])
    moved = {}
    for min_tracking in (-1.0, 0.9):
        search = Search(problem, Settings(seed=0, min_tracking=min_tracking))
        search.tree.nodes[0].fingers = pusher
        assert node_modes(search.tree.nodes[0]) == [()]                # free: the mode allows any motion
        index = search.extend(0, target, ())
        node = search.tree.nodes[index]
        v = node.segment.solutions[0].v
        asked = steered_twist(problem.start, target, search.settings.h)
        moved[min_tracking] = (node.fingers, float(v @ asked / np.linalg.norm(v) / np.linalg.norm(asked)))
    assert moved[-1.0][0] == pusher and moved[-1.0][1] < 0.6
    assert moved[0.9][0] != pusher and moved[0.9][1] >= 0.9


def test_search_stops_when_asked(p5):
    search = Search(p5, Settings(seed=0))
    assert not search.run(should_stop=lambda: True)
    assert len(search.tree.nodes) == 1
