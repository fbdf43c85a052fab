"""Sweeps on Dask: every (task, seed) planned, verified and written once; resumable; a lost worker loses no run."""

from __future__ import annotations

import csv
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cmg_ompl.api import plan
from cmg_ompl.loader import load_problem
from cmg_ompl.errors import ProblemError
from cmg_ompl.sweep import SUMMARY_COLUMNS, Run, make_runs, pending, sweep
from conftest import timeless

ROOT = Path(__file__).resolve().parent.parent
P1 = ROOT / "problems" / "p1_move_pivot.toml"
L_FLIP = ROOT / "examples" / "l_bracket_flip.toml"


def summary(folder: Path) -> list[dict[str, str]]:
    with (folder / "summary.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_local_sweep_writes_every_plan_as_plan_would_and_resumes(tmp_path):
    runs = make_runs([P1, L_FLIP], [0, 1], 20.0, {"max_nodes": 100})
    rows = sweep(runs, tmp_path, jobs=2)
    assert [(r["task"], r["seed"]) for r in rows] == [("p1_move_pivot", 0), ("p1_move_pivot", 1),
                                                      ("l_bracket_flip", 0), ("l_bracket_flip", 1)]
    assert all(r["error"] == "" and r["solved"] is True and r["valid"] is True for r in rows)
    table = summary(tmp_path)
    assert list(table[0]) == list(SUMMARY_COLUMNS)
    assert len(table) == 4
    for path, seed in ((P1, 1), (L_FLIP, 0)):
        problem = load_problem(path)
        expected = plan(problem, seed=seed, time_limit=20.0, max_nodes=100).trajectory.to_json()
        written = (tmp_path / f"{problem.name}-s{seed}.json").read_text()
        assert timeless(written) == timeless(expected)
    before = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}
    progress = []
    again = sweep(runs, tmp_path, jobs=1, on_progress=lambda p: progress.append(p.total))
    assert progress == [0] and pending(runs, tmp_path) == []
    assert [r["run_key"] for r in again] == [r["run_key"] for r in rows]
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")} == before
    changed = make_runs([P1], [0], 20.0, {"max_nodes": 99})
    assert changed[0].run_key != runs[0].run_key
    sweep(changed, tmp_path, jobs=1, on_progress=lambda p: progress.append(p.total))
    assert progress[-1] == 1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "distributed.cli." + args[0], *args[1:]],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = [start("dask_scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        time.sleep(1.0)
        workers = [start("dask_worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                         "--death-timeout", "60") for _ in range(2)]
        processes += workers
        runs = make_runs([P1, L_FLIP], range(4), 20.0, {"max_nodes": 100})
        killed = []

        def kill_one(progress):
            if progress.done == 1 and not killed:
                workers[0].send_signal(signal.SIGKILL)
                killed.append(True)

        rows = sweep(runs, tmp_path, scheduler=address, on_progress=kill_one)
        assert killed
        assert workers[0].wait(timeout=10) == -signal.SIGKILL
        assert len(rows) == 8
        assert all(r["error"] == "" and r["valid"] is True for r in rows)
        assert sorted(p.name for p in tmp_path.glob("*.json")) == sorted(f"{r.stem}.json" for r in runs)
    finally:
        for process in processes:
            process.kill()
            process.wait(timeout=10)


def test_a_crashing_run_is_reported_not_lost(tmp_path):
    # a run whose task no longer parses on the worker (the file changed after validation) raises there
    good = make_runs([P1], [0], 20.0, {"max_nodes": 50})[0]
    broken = Run(good.name, good.source, {**good.task, "object": {**good.task["object"], "mu": -1.0}}, 1,
                 good.time_limit, good.params)
    rows = sweep([good, broken], tmp_path, jobs=1)
    assert rows[0]["error"] == ""
    assert rows[1]["error"].startswith("ProblemError: ") and "object.mu" in rows[1]["error"]
    assert [r["error"] for r in summary(tmp_path)] == [r["error"] for r in rows]
    assert [p.name for p in tmp_path.glob("*.json")] == ["p1_move_pivot-s0.json"]


def test_a_bad_task_is_refused_before_anything_runs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(P1.read_text().replace("mu = 0.3", "mu = -1"))
    with pytest.raises(Exception, match="object.mu"):
        make_runs([P1, bad], [0], 20.0, {})


def test_the_sweep_command_plans_verifies_and_refuses_bad_input(tmp_path, capsys):
    from cmg_ompl.cli import main

    out = tmp_path / "sweep"
    assert main(["sweep", str(P1), "--seeds", "0-1", "--max-nodes", "100", "--time-limit", "20", "--jobs", "1",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 runs (1 task(s) x 2 seed(s))" in printed and "2 of 2 runs solved and verified" in printed
    assert sorted(p.name for p in out.iterdir()) == ["p1_move_pivot-s0.json", "p1_move_pivot-s1.json", "summary.csv"]
    assert main(["sweep", str(P1), "--seeds", "0-1", "--max-nodes", "100", "--time-limit", "20", "--jobs", "1",
                 "--out", str(out)]) == 0
    again = capsys.readouterr()
    assert f"all 2 runs are already in {out} with the same tasks and parameters: nothing to run" in again.out
    assert "2 of 2 runs solved and verified" in again.out and "0/0" not in again.err
    bad = tmp_path / "bad.toml"
    bad.write_text(P1.read_text().replace("mu = 0.3", "mu = -1"))
    for argv, words in ((["sweep", str(P1), str(bad), "--seeds", "0", "--out", str(out)], "object.mu"),
                        (["sweep", str(P1), "--seeds", "x", "--out", str(out)], "--seeds"),
                        (["sweep", str(P1), "--seeds", "0", "--seed", "3", "--out", str(out)], "--seed")):
        assert main(argv) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and words in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["p1_move_pivot-s0.json", "p1_move_pivot-s1.json", "summary.csv"]


def test_two_tasks_of_one_name_are_refused_before_anything_runs(tmp_path, capsys):
    from cmg_ompl.cli import main

    other = tmp_path / "three_fingers.toml"
    other.write_text(P1.read_text().replace("count = 2", "count = 3"))
    with pytest.raises(ProblemError, match=re.escape(f"{other}: name: 'p1_move_pivot' is also the name of {P1}")):
        make_runs([P1, other], [0], None, {})
    out = tmp_path / "sweep"
    assert main(["sweep", str(P1), str(other), "--seeds", "0-1", "--jobs", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and str(P1) in err[0] and str(other) in err[0]
    assert not out.exists()


def test_a_task_name_that_is_no_file_name_is_refused(tmp_path):
    escape = tmp_path / "escape.toml"
    escape.write_text(P1.read_text().replace('name = "p1_move_pivot"', 'name = "../p1"'))
    with pytest.raises(ProblemError, match="name: '../p1' cannot name"):
        make_runs([escape], [0], None, {})


def test_an_interrupted_sweep_keeps_its_finished_runs_says_one_line_and_resumes(tmp_path):
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "cmg_ompl", "sweep", str(P1), "--seeds", "0-5", "--max-nodes", "100",
               "--time-limit", "20", "--jobs", "2", "--out", str(out)]
    process = subprocess.Popen(command, cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        waited = time.perf_counter()
        while not (out / "summary.csv").exists() and time.perf_counter() - waited < 180:
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGINT)        # as a terminal's Ctrl-C: the whole process group
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, err
    assert "Traceback" not in err and "CancelledError" not in err and "WARNING" not in err, err
    lines = [line for line in err.splitlines() if not line.startswith("[")]  # the progress lines
    kept = sorted(p.name for p in out.glob("*.json"))
    assert lines == [f"interrupted by SIGINT: {len(kept)} of 6 runs finished, kept in {out}; the same command "
                     f"resumes the rest"], err
    assert 1 <= len(kept) < 6 and len(summary(out)) == len(kept)
    runs = make_runs([P1], range(6), 20.0, {"max_nodes": 100})
    assert sorted(run.stem for run in pending(runs, out)) == sorted(
        run.stem for run in runs if f"{run.stem}.json" not in kept)
