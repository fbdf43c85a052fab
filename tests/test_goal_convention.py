"""OMPL's goal convention: CMGPlanner plans to its ProblemDefinition's goal, the task's rest requirements on top.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ompl import base as ob

from cmg_ompl.extender import Extender
from cmg_ompl.goals import GoalProblem, GoalRegion, with_goal
from cmg_ompl.planner import CMGPlanner
from cmg_ompl.settings import Settings
from cmg_ompl.setup import make_setup, pose_of, set_pose
from cmg_ompl.verifier import verify

PUSHED = (1.5, 0.5, 0.0)  # P1's block pushed along the floor from x = 3 to x = 1.5, not pivoted into the corner


def test_cmg_plans_to_a_goal_state_set_on_the_simple_setup(p1):
    ss = make_setup(p1)
    si = ss.getSpaceInformation()
    goal = si.allocState()
    set_pose(goal, PUSHED)
    ss.setGoalState(goal, 0.2)
    planner = CMGPlanner(si, p1, seed=0)
    ss.setPlanner(planner)

    status = ss.solve(20.0)

    assert status == ob.PlannerStatus.EXACT_SOLUTION
    path = ss.getSolutionPath()
    end = path.getState(path.getStateCount() - 1)
    assert ss.getGoal().isSatisfied(end)
    assert si.distance(end, goal) <= 0.2
    trajectory = planner.trajectory()
    assert np.allclose(trajectory.steps[-1].q, pose_of(end))
    assert isinstance(planner.planning_problem, GoalProblem)
    report = verify(planner.planning_problem, trajectory)  # the plan, judged against the goal it was given
    assert report.complete, report.summary()
    assert {f.check for f in verify(p1, trajectory).failures} == {"goal"}  # the task's own goal is elsewhere


def test_the_task_goal_make_setup_installs_is_planned_as_the_task_and_rest_applies_at_any_goal(p1):
    ss = make_setup(p1)
    planner = CMGPlanner(ss.getSpaceInformation(), p1, seed=0, simplify=False)
    ss.setPlanner(planner)
    assert ss.solve(20.0) == ob.PlannerStatus.EXACT_SOLUTION
    assert planner.planning_problem is p1
    assert verify(p1, planner.trajectory()).complete


    # The rest requirement applies at whatever goal is planned to: where the task says at_rest, the object must
    # stay there without the fingers. At P1's goal, wedged in the corner, the fingers' help is needed.
    end = planner.search.tree.nodes[planner.search.tree.goal_index]
    resting = dataclasses.replace(p1, goal_at_rest=True)
    anywhere, nowhere = region([], satisfied=True), region([], satisfied=False)
    assert Extender(with_goal(resting, nowhere), Settings()).holds_at(end.q, end.fingers)
    assert not Extender(with_goal(resting, anywhere), Settings()).holds_at(end.q, end.fingers)


def test_an_approximate_solution_reports_the_goal_s_own_distance(p1):
    ss = make_setup(p1)
    si = ss.getSpaceInformation()
    goal = si.allocState()
    set_pose(goal, (2.0, 3.5, 0.0))  # in the air: the two fingers cannot hold the block there
    ss.setGoalState(goal, 0.1)
    planner = CMGPlanner(si, p1, seed=0, simplify=False)
    ss.setPlanner(planner)

    status = ss.solve(1.0)

    assert status == ob.PlannerStatus.APPROXIMATE_SOLUTION
    pdef = ss.getProblemDefinition()
    path = ss.getSolutionPath()
    end = path.getState(path.getStateCount() - 1)
    assert pdef.getSolutionDifference() == pytest.approx(si.distance(end, goal))


def region(targets, threshold: float = 0.5, satisfied: bool | None = None) -> GoalRegion:
    """A disc of radius `threshold` around (2, 0.5) in x, y, whatever the angle (satisfied: every pose or none)."""
    def distance(q):
        return float(np.hypot(q[0] - 2.0, q[1] - 0.5))

    def test(q) -> bool:
        return distance(q) <= threshold if satisfied is None else satisfied

    return GoalRegion(test, distance, threshold, np.array(targets).reshape(-1, 3), 1.0)


def test_with_goal_answers_the_goal_queries_from_the_region(p1):
    problem = with_goal(p1, region([(2.0, 0.5, 0.0), (2.0, 0.5, 1.0)]))
    poses = np.array([[2.0, 0.5, 3.0], [2.0, 1.5, 0.0], [2.2, 0.5, 0.9]])

    assert problem.in_goal(poses).tolist() == [True, False, True]
    assert problem.goal_distance(poses) == pytest.approx([0.0, 2.0, 0.4])
    assert problem.goal_distance(poses[1]) == pytest.approx(2.0)        # 1 at the threshold, as the ellipse norm
    assert problem.goal_for(poses).tolist() == [[2.0, 0.5, 1.0], [2.0, 0.5, 0.0], [2.0, 0.5, 1.0]]
    assert problem.goal.tolist() == [2.0, 0.5, 0.0]                      # the target nearest the start
    assert (problem.obj, problem.fingers, problem.goal_at_rest) == (p1.obj, p1.fingers, p1.goal_at_rest)


def test_a_region_without_targets_steers_each_pose_to_itself(p1):
    problem = with_goal(p1, region([]))
    q = np.array([3.0, 0.5, 0.0])
    assert problem.goal_for(q).tolist() == q.tolist()
    assert problem.goal.tolist() == p1.goal.tolist()
