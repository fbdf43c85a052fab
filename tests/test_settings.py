"""The one parameter table: each Settings field's declaration drives validation, the CLI flags and
docs/parameters.md."""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import fields
from pathlib import Path

import pytest

from cmg_ompl.cli import build_parser, main
from cmg_ompl.settings import (ALL_PARAMS, DEFAULTS, PARAMS, Choice, Interval, Limits, Settings, Switch,
                               add_arguments, given, markdown_table, resolve)
from cmg_ompl.loader import load_problem

REPO = Path(__file__).resolve().parent.parent
P1 = str(REPO / "problems" / "p1_move_pivot.toml")
TABLE_HEADER = "| parameter | default | range | CLI flag | meaning |"

GOOD = {"time_limit": "5", "planner": "random-tree",
        "seed": "7", "goal_bias": "0.5", "goal_expansion": "nearest", "w_r": "3", "h": "0.1", "max_nodes": "50",
        "max_steps_factor": "4", "relocation_attempts": "5", "waypoints": "0", "solver": "quadprog",
        "stability_margin_min": "0.2", "relocation_candidates": "3", "min_tracking": "-1", "restarts": None,
        "stall_attempts": "40", "restart_schedule": "fixed", "simplify": None}
"""A valid value other than the default for every parameter, as typed on the command line (None: a switch, its
flag alone)."""

BAD = {"time_limit": "0", "planner": "rrt*",
       "seed": "-1", "goal_bias": "1.5", "goal_expansion": "random", "w_r": "50", "h": "0", "max_nodes": "2.5",
       "max_steps_factor": "0", "relocation_attempts": "x", "waypoints": "-1", "solver": "nosuchqp",
       "stability_margin_min": "inf", "relocation_candidates": "0", "min_tracking": "nan", "stall_attempts": "0",
       "restart_schedule": "doubling"}
"""An invalid command-line value for every parameter that takes a value (a switch takes none)."""

SWITCHES = {name for name, param in ALL_PARAMS.items() if isinstance(param.range, Switch)}


def readme_table() -> str:
    """The parameter table of docs/parameters.md: from its header line to the end."""
    text = (REPO / "docs" / "parameters.md").read_text(encoding="utf-8") + "\n"
    start = text.index(TABLE_HEADER)
    return text[start:text.index("\n\n", start) + 1]


def test_readme_table_is_the_generated_one():
    expected = markdown_table()
    assert readme_table() == expected, f"docs/parameters.md's table differs; replace it with:\n\n{expected}"


def test_every_field_declares_its_range_flag_and_meaning():
    assert list(PARAMS) == [f.name for f in fields(Settings)]
    assert list(ALL_PARAMS) == [f.name for f in fields(Limits)] + list(PARAMS)
    for name, param in ALL_PARAMS.items():
        prefix = "--no-" if name in SWITCHES and DEFAULTS[name] else "--"
        assert param.flag == prefix + name.replace("_", "-")
        assert param.meaning.endswith(".") and param.meaning[0].isupper()
        assert isinstance(param.range, Interval | Choice | Switch)
        assert param.range.contains(DEFAULTS[name]), name


def test_the_defaults_are_valid_and_unchanged():
    assert Settings().validated() == Settings()
    assert DEFAULTS == {"time_limit": 60.0, "planner": "rrt",
                        "seed": 0, "goal_bias": 0.75, "goal_expansion": "greedy", "w_r": 1.0, "h": 0.2,
                        "max_nodes": 200, "max_steps_factor": 10, "relocation_attempts": 10, "waypoints": 2,
                        "solver": "daqp", "stability_margin_min": None, "relocation_candidates": 1,
                        "min_tracking": 0.9, "restarts": True, "stall_attempts": 150, "restart_schedule": "luby",
                        "simplify": True}


@pytest.mark.parametrize("name, value, range_text", [
    ("w_r", 50.0, "(0, 10]"), ("w_r", math.nan, "(0, 10]"), ("seed", -1, "integer >= 0"),
    ("max_nodes", 2.5, "integer >= 1"), ("goal_bias", True, "[0, 1]"), ("h", 0.0, "(0, 1]"),
    ("stability_margin_min", math.inf, "None or >= 0"), ("goal_expansion", "random", '"greedy", "nearest"'),
    ("solver", "nosuchqp", "installed qpsolvers backend"), ("min_tracking", -1.5, "[-1, 1]"),
])
def test_validation_names_the_parameter_its_value_and_its_range(name, value, range_text):
    with pytest.raises(ValueError) as error:
        Settings(**{name: value}).validated()
    message = str(error.value)
    assert f"{name} = {value!r}" in message
    assert range_text in message


@pytest.mark.parametrize("range_, inside, outside", [
    (Interval(0.0, 1.0), [0.0, 1, 0.5], [-0.1, 1.1, math.nan, None, "0.5", False]),
    (Interval(0.0, 10.0, low_open=True), [10.0, 1e-9], [0.0, 10.5, math.inf]),
    (Interval(1, integer=True), [1, 10**400], [0, 1.0, True]),
    (Interval(0.0, or_none=True), [None, 0.0, 3], [-1e-9, math.inf]),
    (Choice(("a", "b")), ["a", "b"], ["c", None, 1]),
    (Switch(), [True, False], [None, 0, 1, "False"]),
])
def test_ranges_admit_what_they_describe(range_, inside, outside):
    assert all(range_.contains(value) for value in inside)
    assert not any(range_.contains(value) for value in outside)


def test_every_parameter_is_settable_from_plan():
    flags = [word for name, text in GOOD.items() for word in (ALL_PARAMS[name].flag, text) if word is not None]
    args = build_parser().parse_args(["plan", P1, *flags])
    assert set(GOOD) == set(ALL_PARAMS)
    assert given(args) == {"time_limit": 5.0, "planner": "random-tree",
                           "seed": 7, "goal_bias": 0.5, "goal_expansion": "nearest", "w_r": 3.0, "h": 0.1,
                           "max_nodes": 50, "max_steps_factor": 4, "relocation_attempts": 5, "waypoints": 0,
                           "solver": "quadprog", "stability_margin_min": 0.2, "relocation_candidates": 3,
                           "min_tracking": -1.0, "restarts": False, "stall_attempts": 40,
                           "restart_schedule": "fixed", "simplify": False}


def test_omitted_flags_are_not_given():
    assert given(build_parser().parse_args(["plan", P1])) == {}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_value_exits_two_with_one_line_naming_the_flag(capsys, name):
    assert set(BAD) == set(ALL_PARAMS) - SWITCHES
    assert main(["plan", P1, ALL_PARAMS[name].flag, BAD[name]]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert ALL_PARAMS[name].flag in lines[0]


def test_plan_passes_the_flags_to_the_planner(monkeypatch):
    import cmg_ompl.api

    real_plan = cmg_ompl.api.plan
    seen = {}

    def recording_plan(problem, **kwargs):
        result = real_plan(problem, **kwargs)
        seen.update(result.settings)
        return result

    monkeypatch.setattr(cmg_ompl.api, "plan", recording_plan)
    assert main(["plan", P1, "--w-r", "3", "--goal-bias", "0.5", "--waypoints", "1", "--max-nodes", "20"]) in (0, 1)
    assert (seen["w_r"], seen["goal_bias"], seen["waypoints"], seen["max_nodes"]) == (3.0, 0.5, 1, 20)


def test_add_arguments_serves_any_parser():
    parser = argparse.ArgumentParser(prog="sweep")
    add_arguments(parser)
    assert given(parser.parse_args(["--h", "0.5", "--solver", "daqp"])) == {"h": 0.5, "solver": "daqp"}
    with pytest.raises(SystemExit):
        parser.parse_args(["--h", "2"])


def test_help_lists_every_flag_with_its_range_and_says_what_a_switch_does(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    out = re.sub(r"\s+", " ", capsys.readouterr().out)
    for name, param in ALL_PARAMS.items():
        assert param.flag in out
        if name not in SWITCHES:
            assert f"Range {param.range}" in out, name
    assert "--no-restarts Turn restarts off (it is on by default)." in out
    assert "--no-simplify Turn simplify off (it is on by default)." in out
    assert "default True" not in out


# -- the one rule for the values of a run ------------------------------------------------------------------------

class Task:
    """What resolve reads of a problem: the task file's [planner] values."""

    def __init__(self, max_nodes=None, time_limit=None):
        self.max_nodes, self.time_limit = max_nodes, time_limit


@pytest.mark.parametrize("task, given_values, expected", [
    (Task(), {}, (60.0, "rrt", 200)),
    (Task(max_nodes=50, time_limit=3.0), {}, (3.0, "rrt", 50)),
    (Task(max_nodes=50, time_limit=3.0), {"time_limit": 7.0, "max_nodes": 9, "planner": "random-tree"},
     (7.0, "random-tree", 9)),
    (Task(max_nodes=50, time_limit=3.0), {"time_limit": None, "max_nodes": None, "planner": None}, (3.0, "rrt", 50)),
])
def test_resolve_takes_a_given_value_then_the_task_files_then_the_default(task, given_values, expected):
    limits, settings = resolve(task, given_values)
    assert (limits.time_limit, limits.planner, settings.max_nodes) == expected


@pytest.mark.parametrize("given_values, words", [({"time_limit": 0.0}, "time_limit = 0.0"),
                                                 ({"time_limit": 1e7}, "time_limit"),
                                                 ({"planner": "rrt*"}, "planner = 'rrt*'"),
                                                 ({"max_nodes": 0}, "max_nodes = 0"),
                                                 ({"frobnicate": 1}, "unknown planner parameter 'frobnicate'")])
def test_resolve_refuses_a_value_out_of_range_or_an_unknown_name(given_values, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        resolve(Task(), given_values)


def test_plan_honours_the_task_files_time_limit(tmp_path):
    import cmg_ompl

    # P3 with a node cap of 2 per tree: restarts go on until the time limit, which only the task file sets
    path = tmp_path / "p3_limited.toml"
    path.write_text((REPO / "problems" / "p3_unpacking.toml").read_text().replace(
        "[planner]", "[planner]\ntime_limit = 0.5").replace("max_nodes = 200", "max_nodes = 2"))
    problem = load_problem(path)
    assert problem.time_limit == 0.5
    result = cmg_ompl.plan(problem)
    assert result.limits.time_limit == 0.5 and result.settings["max_nodes"] == 2
    assert not result.trajectory.solved and result.stopped_by == "time_limit"
    trajectory = result.trajectory
    assert 0.4 <= trajectory.planning_time_s + (trajectory.simplification_time_s or 0.0) <= 1.0

