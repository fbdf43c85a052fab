"""Progress of a running plan: the snapshots api.plan passes on, and the live line on a terminal."""

from __future__ import annotations

import io

import numpy as np

from cmg_ompl.api import plan
from cmg_ompl.loader import load_problem
from cmg_ompl.progress import Progress, ProgressLine
from conftest import problem_file, timeless


def test_progress_reports_the_growing_search_and_changes_no_result():
    problem = load_problem(problem_file("p3"))
    seen: list[Progress] = []
    plain = plan(problem, seed=1, time_limit=1e5)
    watched = plan(problem, seed=1, time_limit=1e5, progress=seen.append)
    assert np.array_equal(plain.poses, watched.poses) and np.array_equal(plain.parents, watched.parents)
    assert timeless(watched.trajectory.to_json()) == timeless(plain.trajectory.to_json())
    assert seen, "a run of more than 0.1 s reports at least once"
    assert all(0 < p.nodes <= watched.trajectory.tree_nodes and p.time_limit == 1e5 for p in seen)
    assert [p.elapsed for p in seen] == sorted(p.elapsed for p in seen)
    assert min(p.best_goal_distance for p in seen) >= problem.goal_distance(watched.trajectory.steps[-1].q) - 1e-12


def test_progress_line_waits_for_its_delay_then_rewrites_one_line_and_clears_it():
    stream = io.StringIO()
    line = ProgressLine(stream, delay=1.0)
    line(Progress(0.5, 60.0, 3, 4.2))
    assert stream.getvalue() == ""
    line(Progress(1.2, 60.0, 9, 2.5, trees=2))
    assert stream.getvalue() == "\r\x1b[Ktrees 2 | tree nodes 9 | best goal distance 2.5 | 1.2 s of 60 s"
    line.clear()
    assert stream.getvalue().endswith("\r\x1b[K") and "\n" not in stream.getvalue()
