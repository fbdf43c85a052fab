"""Contact-aware path simplification: every simplified plan is valid, never longer, deterministic, and written and
read back whole."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from cmg_ompl import load_problem, plan, simplify, verify
from cmg_ompl.cli import main
from cmg_ompl.modes import Mode
from cmg_ompl.trajectory import EnvContact, FingerContact, Step, Trajectory

REPO = Path(__file__).resolve().parent.parent
PROBLEMS = sorted((REPO / "problems").glob("p*.toml"))
P1 = REPO / "problems" / "p1_move_pivot.toml"


def counts(t: Trajectory) -> tuple[int, int, int]:
    return t.contact_modes_in_path, t.finger_relocations, t.distinct_contact_states


def test_motion_states_leave_the_rests_out_and_total_turn_sums_each_steps_turn():
    floor = (EnvContact((0.0, 0.0), (0.0, 1.0), Mode.FIXED, (1.0, 0.0)),)
    sliding = (EnvContact((0.0, 0.0), (0.0, 1.0), Mode.LEFT, (1.0, 0.0)),)
    a = (FingerContact(0, (0.1, 0.0), (1.0, 0.0), (0.0, 0.0)),)
    b = (FingerContact(0, (0.2, 0.0), (1.0, 0.0), (0.0, 0.0)),)
    steps = (Step((0.0, 0.0, 0.0), (), floor),                  # start: rest, no fingers
             Step((0.0, 0.0, 0.0), a, sliding),                  # fingers on: slide
             Step((1.0, 0.0, 3.1), a, sliding),                  # slide with a turn
             Step((2.0, 0.0, -3.1), a, floor),                   # rest before the relocation (turned across pi)
             Step((2.0, 0.0, -3.1), b, sliding),                 # new fingers: slide
             Step((3.0, 0.0, -3.1), b, floor))                   # final rest
    t = Trajectory("toy", True, 0, 0.0, steps, tree_nodes=1, path_nodes=1)
    assert (t.distinct_contact_states, t.motion_states, t.finger_states) == (5, 2, 2)
    assert t.total_turn == pytest.approx(3.1 + (2 * 3.141592653589793 - 6.2))
    stats = json.loads(t.to_json())["stats"]
    assert (stats["motion_states"], stats["finger_states"]) == (2, 2)
    assert Trajectory.from_json(t.to_json()).stats() == t.stats()


@pytest.fixture(scope="module")
def p1_raw():
    problem = load_problem(P1)
    return problem, plan(problem, seed=0, time_limit=60, simplify=False).trajectory


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_simplify_keeps_every_plan_valid_and_never_lengthens_it(path):
    problem = load_problem(path)
    raw = plan(problem, seed=0, time_limit=60, simplify=False).trajectory
    simplified = simplify(problem, raw, seed=0)
    assert verify(problem, simplified).valid
    assert simplified.solved == raw.solved
    assert all(a <= b for a, b in zip(counts(simplified), counts(raw)))
    assert simplified.unsimplified == raw.path_stats()
    assert simplified.simplification_time_s > 0.0
    assert simplified.planning_time_s == raw.planning_time_s


def test_p1_loses_its_needless_relocation():
    problem = load_problem(P1)
    raw = plan(problem, seed=1, time_limit=60, simplify=False).trajectory
    simplified = simplify(problem, raw, seed=1)
    assert (raw.finger_relocations, simplified.finger_relocations) == (2, 1)
    assert (raw.contact_modes_in_path, simplified.contact_modes_in_path) == (6, 3)
    assert simplified.steps[0].q == raw.steps[0].q


def test_a_plan_at_the_floor_is_returned_as_it_is_without_a_search():
    problem = load_problem(REPO / "examples" / "l_bracket_flip.toml")
    raw = plan(problem, seed=0, time_limit=60, simplify=False).trajectory
    assert (raw.motion_states, raw.finger_relocations) == (1, 1) and not raw.steps[0].fingers
    simplified = simplify(problem, raw, seed=0)
    assert simplified.steps == raw.steps and simplified.unsimplified == raw.path_stats()
    again = simplify(problem, simplified, seed=0)
    assert again.steps == raw.steps and again.unsimplified == raw.path_stats()


def test_simplify_is_deterministic_for_a_seed(p1_raw):
    problem, raw = p1_raw
    assert simplify(problem, raw, seed=3).steps == simplify(problem, raw, seed=3).steps


@pytest.mark.parametrize("mutation", ["floor", "teleport"])
def test_simplification_adds_no_failure_to_a_mutated_plan(p1_raw, mutation):
    problem, raw = p1_raw
    steps = list(raw.steps)
    k = len(steps) // 2
    x, y, theta = steps[k].q
    steps[k] = replace(steps[k], q=(x, y - 0.2, theta) if mutation == "floor" else (x + 1.0, y, theta))
    broken = replace(raw, steps=tuple(steps))
    assert not verify(problem, broken).valid
    result = simplify(problem, broken, seed=0)
    failing = {result.steps[f.step] for f in verify(problem, result).failures if f.step is not None}
    assert failing <= set(broken.steps)  # simplification adds no failure: what fails was in the input


def test_plan_simplifies_on_request_and_the_file_round_trips():
    problem = load_problem(P1)
    result = plan(problem, seed=0, time_limit=60, simplify=True)
    trajectory = result.trajectory
    assert trajectory.unsimplified is not None and trajectory.simplification_time_s is not None
    assert result.settings["simplify"] is True
    data = json.loads(trajectory.to_json())
    assert data["simplification_time_s"] >= 0.0
    assert data["stats"]["distinct_contact_states"] == trajectory.distinct_contact_states
    assert set(data["stats"]["unsimplified"]) == {"path_nodes", "contact_modes_in_path", "distinct_contact_states",
                                                  "finger_relocations", "steps", "motion_states", "finger_states"}
    again = Trajectory.from_json(trajectory.to_json())
    assert again.to_json() == trajectory.to_json()
    assert again.unsimplified == trajectory.unsimplified


def test_plans_are_simplified_by_default_and_a_raw_plan_has_no_simplification_keys():
    problem = load_problem(P1)
    assert plan(problem, seed=0, time_limit=60).trajectory.unsimplified is not None
    trajectory = plan(problem, seed=0, time_limit=60, simplify=False).trajectory
    data = json.loads(trajectory.to_json())
    assert "simplification_time_s" not in data and "unsimplified" not in data["stats"]
    assert data["stats"]["path_nodes"] == trajectory.path_nodes


def test_simplify_command_writes_a_valid_shorter_plan(tmp_path, p1_raw, capsys):
    problem, raw = p1_raw
    source, out = tmp_path / "raw.json", tmp_path / "short.json"
    source.write_text(raw.to_json(), encoding="utf-8")
    assert main(["simplify", str(P1), str(source), "-o", str(out)]) == 0
    short = Trajectory.from_json(out.read_text(encoding="utf-8"))
    assert verify(problem, short).complete
    assert short.contact_modes_in_path < raw.contact_modes_in_path
    assert "contact modes 7 -> " in capsys.readouterr().out


@pytest.mark.parametrize("text, fault", [("{", "(json)"), ('{"format": "x"}', "format"),
                                          ("other-problem", "problem")])
def test_simplify_command_bad_input_is_one_line_and_exit_two(tmp_path, p1_raw, capsys, text, fault):
    _, raw = p1_raw
    source = tmp_path / "bad.json"
    source.write_text(raw.to_json().replace('"p1_move_pivot"', '"p2_pick_blade"') if text == "other-problem"
                      else text, encoding="utf-8")
    assert main(["simplify", str(P1), str(source), "-o", str(tmp_path / "out.json")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {source}") and fault in lines[0]
    assert not (tmp_path / "out.json").exists()


@pytest.mark.parametrize("task, plan_file, seed", [
    # a chain lands on a later step's pose with fingers that overlap a wall there unless the landing checks them
    ("p6_inhand_t", "p6_s5_raw.json", 5),
    # a chain ends 4e-5 from a later step's pose on the tabletop, where the load follows the twist's direction: a
    # landing twist allowed 1e-5 absolute error was 25 % off and failed the verifier's quasistatic check
    ("p7_planar_passage", "p7_s38_raw.json", 38),
])
def test_a_landing_is_a_valid_step(task, plan_file, seed):
    """Stored raw plans (P6 seed 5, P7 seed 38 of the paper's criterion) whose shortcuts once landed invalidly."""
    problem = load_problem(REPO / "problems" / f"{task}.toml")
    raw = Trajectory.from_json((REPO / "tests" / "data" / plan_file).read_text())
    assert verify(problem, raw).valid
    result = simplify(problem, raw, seed=seed)
    assert verify(problem, result).valid
    assert result.contact_modes_in_path < raw.contact_modes_in_path
