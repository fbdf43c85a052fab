"""`cmg-ompl benchmark` and `cmg_ompl.benchmark`: configurations by OMPL name, verified runs, OMPL's database schema
and log format, resuming, Dask, the picture.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
Time limits are small: these tests check what is recorded, not who wins (benchmarks/ompl_benchmark.py does).
"""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import pytest

import cmg_ompl
from cmg_ompl.benchmark_configs import KNOWN, Config, ConfigError, parse_configs
from cmg_ompl.cli import main

ROOT = Path(__file__).resolve().parent.parent
P1 = ROOT / "problems" / "p1_move_pivot.toml"
THREE = "cmg,RRT[range=0.2],KPIECE1"
OMPL_RUN_COLUMNS = {"id", "experimentid", "plannerid", "time", "memory", "status", "solved", "approximate_solution",
                    "graph_states", "graph_motions", "valid_segment_fraction"}


@pytest.fixture
def task(tmp_path) -> Path:
    """P1 copied to a folder outside the repository, under another file name."""
    path = tmp_path / "some" / "dir" / "my_task.toml"
    path.parent.mkdir(parents=True)
    shutil.copy(P1, path)
    return path


def table_columns(db: sqlite3.Connection, table: str) -> set[str]:
    return {row[1] for row in db.execute(f"PRAGMA table_info({table})")}


def test_configurations_are_ompl_names_with_settings():
    configs = parse_configs("cmg, rrt[range=0.2], RRT[range=0.5,goal_bias=0.1],KPIECE1,BITstar")
    assert [c.name for c in configs] == ["CMG", "RRT[range=0.2]", "RRT[range=0.5,goal_bias=0.1]", "KPIECE1",
                                         "BITstar"]
    assert configs[1] == Config("RRT", (("range", 0.2),))
    assert parse_configs("cmg[goal_bias=0.5,simplify=true]")[0].settings == (("goal_bias", 0.5), ("simplify", True))
    for text, words in (("RRTfoo", "known planners: " + ", ".join(KNOWN)), ("RRT[rnge=1]", "setRnge"),
                        ("RRT[range=x]", "expected a number"), ("cmg[goal_bias=3]", "out of range"),
                        ("cmg[seed=3]", "run number"), ("RRT,rrt", "twice"), ("RRT[range]", "key=value")):
        with pytest.raises(ConfigError, match=words.replace("[", r"\[")):
            parse_configs(text)


def test_the_command_benchmarks_a_task_outside_the_repository_resumes_and_draws(task, tmp_path, capsys):
    out, logs = tmp_path / "r.db", tmp_path / "logs"
    argv = ["benchmark", str(task), "--planners", THREE, "--runs", "2", "--time-limit", "0.3", "--out", str(out),
            "--logs", str(logs)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "p1_move_pivot | CMG: solved" in printed and "p1_move_pivot | KPIECE1: solved" in printed
    with sqlite3.connect(out) as db:
        assert {"experiments", "plannerConfigs", "runs", "progress", "enums"} <= {
            row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        assert OMPL_RUN_COLUMNS | {"verified", "run"} <= table_columns(db, "runs")
        runs = db.execute("SELECT p.name, r.run, r.solved, r.verified, r.time FROM runs r JOIN plannerConfigs p "
                          "ON r.plannerid = p.id").fetchall()
        settings = dict(db.execute("SELECT name, settings FROM plannerConfigs"))
        experiment = db.execute("SELECT name, timelimit, runcount FROM experiments").fetchall()
        assert db.execute("SELECT COUNT(*) FROM bestPlannerConfigs").fetchone()[0] == 3
    assert sorted((name, run) for name, run, *_ in runs) == [
        (f"geometric_{name}", run) for name in ("CMG", "KPIECE1", "RRT[range=0.2]") for run in (0, 1)]
    assert all(solved in (0, 1) and verified in (0, 1) and seconds > 0 for _, _, solved, verified, seconds in runs)
    assert "range = 0.2\n;" in settings["geometric_RRT[range=0.2]"]
    assert "simplify = False\n;" in settings["geometric_CMG"]
    assert experiment == [("p1_move_pivot", 0.3, 2)]
    assert sorted(p.name for p in logs.iterdir()) == ["p1_move_pivot.log"]

    assert main([*argv[:4], "--runs", "3", *argv[6:]]) == 0                 # adds run 2 of each configuration only
    assert "3 run(s)" in capsys.readouterr().out
    with sqlite3.connect(out) as db:
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 9
        assert db.execute("SELECT COUNT(*) FROM experiments").fetchone()[0] == 1
        assert db.execute("SELECT runcount FROM experiments").fetchone()[0] == 3
    picture = tmp_path / "bench.png"
    assert main(["benchmark", "--plot", str(out), "-o", str(picture)]) == 0
    assert "1 experiment(s)" in capsys.readouterr().out
    assert picture.stat().st_size > 10_000


def test_the_log_reads_into_the_same_runs_with_ompls_parser(task, tmp_path):
    from ompl import tools as ot

    out, logs = tmp_path / "r.db", tmp_path / "logs"
    records = cmg_ompl.benchmark([task], "cmg,RRTstar[range=0.2]", runs=1, time_limit=0.3, out=out, logs=logs)
    parsed = tmp_path / "parsed.db"
    ot.readBenchmarkLog(str(parsed), [str(logs / "p1_move_pivot.log")], False)
    query = ("SELECT p.name, p.settings, r.run, r.solved, r.verified, r.time, r.graph_states FROM runs r "
             "JOIN plannerConfigs p ON r.plannerid = p.id ORDER BY p.name")
    with sqlite3.connect(out) as ours, sqlite3.connect(parsed) as theirs:
        assert ours.execute(query).fetchall() == theirs.execute(query).fetchall()
        assert ours.execute("SELECT COUNT(*) FROM progress").fetchone()[0] > 0       # RRT*'s best-cost samples
        assert (ours.execute("SELECT COUNT(*) FROM progress").fetchone()
                == theirs.execute("SELECT COUNT(*) FROM progress").fetchone())
        assert (ours.execute("SELECT name, timelimit, version, hostname, task_hash FROM experiments").fetchall()
                == theirs.execute("SELECT name, timelimit, version, hostname, task_hash FROM experiments").fetchall())
    assert [(r["planner"], r["run"]) for r in records] == [("CMG", 0), ("RRTstar[range=0.2]", 0)]
    again = cmg_ompl.benchmark([task], "cmg", runs=1, time_limit=0.2, out=out, logs=logs)   # another experiment
    assert [(r["planner"], r["time_limit"]) for r in again] == [("CMG", 0.2)]
    assert sorted(p.name for p in logs.iterdir()) == ["p1_move_pivot-2.log", "p1_move_pivot.log"]
    assert "\n0.2 seconds per run\n" in (logs / "p1_move_pivot-2.log").read_text()


def test_the_python_entry_returns_one_record_per_run_and_writes_nothing_unasked(task, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    records = cmg_ompl.benchmark([task], ["cmg", "RRT[range=0.2]"], runs=1, time_limit=0.2)
    assert sorted(tmp_path.rglob("*")) == before
    assert [(r["task"], r["planner"], r["run"]) for r in records] == [("p1_move_pivot", "CMG", 0),
                                                                       ("p1_move_pivot", "RRT[range=0.2]", 0)]
    for record in records:
        assert record["verified"] in (0, 1) and record["solved"] in (0, 1) and record["time_limit"] == 0.2
        assert {"time", "memory", "status", "graph_states"} <= set(record)


def test_bad_input_is_one_line_and_exit_2_and_touches_no_file(task, tmp_path, capsys):
    not_a_db = tmp_path / "notes.db"
    not_a_db.write_text("my notes\n")
    for argv, words in (
            (["benchmark", str(task), "--planners", "cmg,RRTfoo", "--out", str(tmp_path / "a.db")],
             "known planners: CMG, RRT, RRTConnect"),
            (["benchmark", str(task), "--planners", "cmg", "--runs", "1", "--time-limit", "0.1", "--out",
              str(not_a_db)], "not an SQLite results database"),
            (["benchmark", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "a.db")], "missing.toml"),
            (["benchmark", str(task)], "--out"),
            (["benchmark", "--plot", str(tmp_path / "none.db"), "-o", str(tmp_path / "b.png")], "no such file"),
            (["benchmark", "--plot", str(not_a_db)], "-o")):
        assert main(argv) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and words in err[0], err
    assert not_a_db.read_text() == "my notes\n"
    assert not (tmp_path / "a.db").exists()


def test_runs_on_a_local_dask_cluster_land_in_one_experiment(task, tmp_path):
    out = tmp_path / "r.db"
    records = cmg_ompl.benchmark([task], "cmg", runs=2, time_limit=0.3, out=out, jobs=2)
    assert sorted((r["planner"], r["run"]) for r in records) == [("CMG", 0), ("CMG", 1)]
    assert all("verified" in r for r in records)
    with sqlite3.connect(out) as db:
        assert db.execute("SELECT COUNT(*) FROM experiments").fetchone()[0] == 1
