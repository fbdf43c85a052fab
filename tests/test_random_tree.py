"""CMGRandomTree (the paper's Algorithm 2) under OMPL's SimpleSetup and Benchmark, and its Search loop.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
"""

from __future__ import annotations

import time

import pytest
from ompl import base as ob
from ompl import tools as ot
from ompl import util as ou

import cmg_ompl
from cmg_ompl.api import plan
from cmg_ompl.cli import main
from cmg_ompl.extender import node_modes
from cmg_ompl.planner import CMGPlanner, CMGRandomTree
from cmg_ompl.search import RandomTreeSearch
from cmg_ompl.settings import Settings
from cmg_ompl.setup import make_setup, pose_of
from cmg_ompl.verifier import verify
from conftest import problem_file

SOLVE_TIME = 20.0


def test_solves_p1_through_simple_setup(p1):
    ss = make_setup(p1)
    planner = cmg_ompl.CMGRandomTree(ss.getSpaceInformation(), p1, seed=0)
    ss.setPlanner(planner)

    assert ss.solve(SOLVE_TIME) == ob.PlannerStatus.EXACT_SOLUTION
    assert ss.getSolutionPlannerName() == "CMGRandomTree"
    assert isinstance(planner.search, RandomTreeSearch)
    path = ss.getSolutionPath()
    assert p1.in_goal(pose_of(path.getState(path.getStateCount() - 1)))
    trajectory = planner.trajectory()
    assert trajectory.solved
    assert verify(p1, trajectory).valid
    assert planner.last_error is None


def test_each_sample_is_extended_from_every_node_under_every_mode(p1):
    search = RandomTreeSearch(p1, Settings(seed=0, goal_bias=0.0, max_nodes=1000))
    calls: list[tuple[int, tuple[str, ...]]] = []
    extend = search.extend

    def recording_extend(index, q_rand, mode, should_stop=lambda: False):
        calls.append((index, mode))
        return extend(index, q_rand, mode, should_stop)

    search.extend = recording_extend
    for _ in range(2):
        before = len(search.tree.nodes)
        calls.clear()
        search._iterate(lambda: False)
        assert not search.solved
        assert calls == [(i, mode) for i in range(before) for mode in node_modes(search.tree.nodes[i])]
    assert len(search.tree.nodes) > 1


def test_greedy_goal_sample_sweeps_only_nodes_not_yet_sent_to_the_goal(p1):
    search = RandomTreeSearch(p1, Settings(seed=0, goal_bias=1.0, max_nodes=1000))
    swept: list[int] = []
    expand = search._expand

    def recording_expand(index, q_rand, should_stop):
        swept.append(index)
        expand(index, q_rand, should_stop)

    search._expand = recording_expand
    search._iterate(lambda: False)
    grown = len(search.tree.nodes)
    search._iterate(lambda: False)
    assert grown > 1
    assert swept == list(range(grown))


def test_node_cap_is_respected(p5):
    search = RandomTreeSearch(p5, Settings(seed=0, max_nodes=7))
    assert not search.run()
    assert search.extensions == 7
    assert sum(1 for n in search.tree.nodes if not n.waypoint) == 8


def test_time_limit_is_honoured(p5):
    ss = make_setup(p5)
    ss.setPlanner(CMGRandomTree(ss.getSpaceInformation(), p5, seed=0))
    started = time.perf_counter()
    status = ss.solve(0.3)
    assert time.perf_counter() - started < 3.0
    assert status != ob.PlannerStatus.EXACT_SOLUTION


def test_plan_and_the_command_line_pick_the_planner_by_name(p1, capsys):
    result = plan(p1, seed=0, time_limit=SOLVE_TIME, max_nodes=3, planner="random-tree", restarts=False)
    assert result.trajectory.tree_nodes == 4
    with pytest.raises(ValueError, match="planner = 'prm' is out of its range"):
        plan(p1, planner="prm")
    assert main(["plan", str(problem_file("p1")), "--planner", "random-tree", "--max-nodes", "3", "--no-restarts"]
                ) == 1
    assert "NOT solved" in capsys.readouterr().out
    assert main(["plan", str(problem_file("p1")), "--planner", "prm"]) == 2


def test_benchmark_logs_both_planners_by_name(p1):
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    ss = make_setup(p1)
    benchmark = ot.Benchmark(ss, "algorithms 1 and 2")
    benchmark.addPlannerAllocator(lambda si: CMGPlanner(si, p1))
    benchmark.addPlannerAllocator(lambda si: CMGRandomTree(si, p1))
    benchmark.benchmark(ot.Request(maxTime=SOLVE_TIME, runCount=1, displayProgress=False, saveConsoleOutput=False))
    planners = benchmark.getRecordedExperimentData().planners
    assert [pe.name for pe in planners] == ["geometric_CMG", "geometric_CMGRandomTree"]
    assert all(run["solved BOOLEAN"] == "1" for pe in planners for run in pe.runs)
