"""Robustness: fuzzed task files, QP solver faults, degenerate geometry, a start that cannot move, time limits,
determinism across processes and the atomic --out of the command line.

OMPL objects are created inside the test functions only (module globals make nanobind report leaks at exit).
Plans run under `deadline`, so a planner that ignores its time limit fails the test instead of hanging the suite.
"""

from __future__ import annotations

import contextlib
import copy
import errno
import json
import math
import os
import re
import reprlib
import signal
import subprocess
import sys
import time
import tomllib
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl import qp
from cmg_ompl.api import plan
from cmg_ompl.cli import main
from cmg_ompl.errors import ProblemError
from cmg_ompl.loader import load_problem, parse_problem
from cmg_ompl.problem import Problem
from cmg_ompl.trajectory import Trajectory
from cmg_ompl.verifier import verify
from conftest import PROBLEM_FILES, REPO, problem_file

P1, P2, P7 = (problem_file(name) for name in ("p1", "p2", "p7"))


class Overran(BaseException):
    """A call ran past its deadline. A BaseException, so CMGPlanner.solve's `except Exception` lets it through."""


@contextlib.contextmanager
def deadline(seconds: float):
    """Raise Overran inside the block once `seconds` of wall time have passed (SIGALRM; main thread only)."""
    def expire(signum, frame):
        raise Overran(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def base_task(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def assert_clean_plan(problem: Problem, time_limit: float, **params):
    """Plan and verify under a deadline; the planner must not crash and any trajectory it returns must verify."""
    with deadline(time_limit + 10.0):
        result = plan(problem, time_limit=time_limit, **params)
        report = verify(problem, result.trajectory)
    assert result.status != "Crash", "CMGPlanner.solve caught an exception"
    assert report.steps_checked == len(result.trajectory.steps)
    assert report.valid, report.summary()
    return result


# -- fuzzed task files -------------------------------------------------------------------------------------------

FUZZ_SEED = 20261214
FUZZ_MUTANTS = 200          # parsed; the first FUZZ_PLANS that parse are also planned and verified
FUZZ_PLANS = 15
FUZZ_CLI_RUNS = 24          # the first mutants also go through `cmg-ompl plan` (benchmarks/soak.py --cli: all 200)

EXTREMES = (1e300, -1e300, 0, 0.0, -0.0, 1e-300, -1e-300, math.nan, math.inf, -math.inf, 2**63, 10**400, -10**400)
WRONG_TYPES = ("1.0", [1.0], {"x": 1.0}, True, False, [], {})
DEGENERATE_POLYGONS = {
    "collinear": [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]],
    "repeated vertex": [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
    "bowtie": [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
    "closed ring": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]],
    "sliver": [[0.0, 0.0], [1.0, 0.0], [0.5, 1.5e-9]],
    "tiny": [[0.0, 0.0], [1e-300, 0.0], [0.0, 1e-300]],
    "huge": [[-1e300, -1e300], [1e300, -1e300], [1e300, 1e300], [-1e300, 1e300]],
    "two vertices": [[0.0, 0.0], [1.0, 0.0]],
}


def _paths(node, prefix=()):
    """The path of every table entry and array element below node, outermost first."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield prefix + (key,)
        if isinstance(value, (dict, list)):
            yield from _paths(value, prefix + (key,))


def _at(node, path):
    for key in path:
        node = node[key]
    return node


def _pick(rng, items):
    return items[int(rng.integers(len(items)))]


def _mutate_generic(rng, data) -> str:
    """Drop a key, give a value a wrong type, or set a number to an extreme or a scaled value."""
    kind = _pick(rng, ("drop", "wrong type", "extreme", "scale"))
    paths = list(_paths(data))
    if kind == "drop":
        path = _pick(rng, [p for p in paths if isinstance(_at(data, p[:-1]), dict)])
        del _at(data, path[:-1])[path[-1]]
        return f"drop {path}"
    if kind == "wrong type":
        path = _pick(rng, paths)
        _at(data, path[:-1])[path[-1]] = copy.deepcopy(_pick(rng, WRONG_TYPES))
        return f"wrong type at {path}"
    numbers = [p for p in paths if type(_at(data, p)) in (int, float)]
    path = _pick(rng, numbers)
    value = _pick(rng, EXTREMES) if kind == "extreme" else _at(data, path) * _pick(rng, (1e-6, 0.5, 2.0, 1e6, -1.0))
    _at(data, path[:-1])[path[-1]] = value
    return f"{path} = {reprlib.repr(value)}"


def _mutate_specific(rng, data) -> str:
    """A structural fault: a degenerate polygon, an odd object box, an obstacle over the start, a start outside
    the bounds, or swapped (or empty) bounds."""
    kind = _pick(rng, ("polygon", "object box", "cover start", "start outside", "swap bounds"))
    if kind == "polygon":
        name = _pick(rng, list(DEGENERATE_POLYGONS))
        shape = {"vertices": copy.deepcopy(DEGENERATE_POLYGONS[name])}
        if rng.random() < 0.5:
            data["object"].pop("box", None)
            data["object"].update(shape)
            return f"object {name}"
        data.setdefault("obstacles", []).append(shape)
        return f"obstacle {name}"
    if kind == "object box":
        box = [_pick(rng, (2.0, 0.01, 1e300, 0.0, -1.0, 1e-300)), _pick(rng, (0.01, 2.0, 1e300, 1e-300))]
        data["object"].pop("vertices", None)
        data["object"]["box"] = box
        return f"object box {box}"
    if kind == "cover start":
        x, y = data["start"]["q"][:2]
        r = _pick(rng, (0.01, 0.5, 5.0, 1e300))
        data.setdefault("obstacles", []).append({"box": [x - r, y - r, x + r, y + r]})
        return f"obstacle of half-side {r} over the start"
    if kind == "start outside":
        axis = int(rng.integers(2))
        beyond = _pick(rng, (1e-9, 1.0, 1e300))
        data["start"]["q"][axis] = data["bounds"]["xy"[axis]][1] + beyond
        return f"start {'xy'[axis]} {beyond} beyond the bounds"
    axis = _pick(rng, ("x", "y", "theta"))
    low, high = data["bounds"].get(axis, [-math.pi, math.pi])
    data["bounds"][axis] = [high, low] if rng.random() < 0.7 else [low, low]
    return f"bounds.{axis} = {data['bounds'][axis]}"


@lru_cache(maxsize=1)
def fuzz_mutants() -> tuple[tuple[str, dict], ...]:
    """FUZZ_MUTANTS (label, task dict) pairs: one structural or generic mutation of a benchmark task, sometimes
    followed by a generic one."""
    rng = np.random.default_rng(FUZZ_SEED)
    bases = [base_task(path) for path in PROBLEM_FILES]
    mutants = []
    for _ in range(FUZZ_MUTANTS):
        data = copy.deepcopy(_pick(rng, bases))
        labels = [data["name"], (_mutate_specific if rng.random() < 0.4 else _mutate_generic)(rng, data)]
        if rng.random() < 0.4:
            labels.append(_mutate_generic(rng, data))
        mutants.append(("; ".join(labels), data))
    return tuple(mutants)


def test_fuzzed_task_files_raise_problem_error_or_parse():
    accepted = rejected = 0
    escaped = []
    for index, (label, data) in enumerate(fuzz_mutants()):
        source = f"mutant{index}.toml"
        try:
            problem = parse_problem(data, source)
        except ProblemError as error:
            assert re.match(rf"{re.escape(source)}: [^:]+: \S", str(error)), (label, str(error))
            rejected += 1
        except Exception as error:  # noqa: BLE001 - any other exception is the failure being looked for
            escaped.append((index, label, type(error).__name__, str(error)))
        else:
            assert isinstance(problem, Problem)
            accepted += 1
    assert accepted >= FUZZ_PLANS and rejected >= FUZZ_MUTANTS // 2, (accepted, rejected)
    assert not escaped, "\n".join(map(str, escaped))


def test_fuzzed_task_files_that_parse_plan_and_verify_cleanly():
    planned = 0
    for index, (label, data) in enumerate(fuzz_mutants()):
        try:
            problem = parse_problem(data, f"mutant{index}.toml")
        except Exception:  # noqa: BLE001 - the parse test above judges these
            continue
        with deadline(10.0):
            result = plan(problem, time_limit=0.3, max_nodes=20)
            report = verify(problem, result.trajectory)
        assert result.status != "Crash", (label, "CMGPlanner.solve caught an exception")
        assert report.steps_checked == len(result.trajectory.steps), label
        planned += 1
        if planned == FUZZ_PLANS:
            break
    assert planned == FUZZ_PLANS


def toml_text(node: dict) -> str:
    """A TOML document of a task dict, tables inline, whatever its mutation made of it: nan and inf as TOML writes
    them, an integer beyond 64 bits as written (a TOML error for the reader, as in a real file)."""
    def value(item) -> str:
        if isinstance(item, bool):
            return "true" if item else "false"
        if isinstance(item, float):
            return "nan" if math.isnan(item) else ("inf" if item > 0 else "-inf") if math.isinf(item) else repr(item)
        if isinstance(item, int):
            return str(item)
        if isinstance(item, str):
            return json.dumps(item)
        if isinstance(item, list):
            return "[" + ", ".join(map(value, item)) + "]"
        return "{" + ", ".join(f"{json.dumps(key)} = {value(entry)}" for key, entry in item.items()) + "}"

    return "".join(f"{json.dumps(key)} = {value(entry)}\n" for key, entry in node.items())


def plan_from_the_command_line(path: Path, out: Path, run=None) -> tuple[int, str]:
    """`cmg-ompl plan path --time-limit 1 --out out` (run(argv) -> (status, stderr): main() in this process by
    default); AssertionError unless it ends in 0, 1 or 2 with no traceback, an exit 2 with one error line and no
    file, and else a complete trajectory file, with nothing else in out's folder."""
    argv = ["plan", str(path), "--time-limit", "1", "--out", str(out)]
    status, err = run(argv) if run is not None else (main(argv), "")
    assert status in (0, 1, 2) and "Traceback" not in err, (path, status, err)
    if status == 2:
        assert not out.exists(), path
    else:
        assert Trajectory.from_json(out.read_text(encoding="utf-8"), source=str(out)).steps, path
    assert {p.name for p in out.parent.iterdir()} <= {path.name, out.name}, path
    return status, err


def test_fuzzed_task_files_through_the_command_line_end_in_0_1_or_2_with_whole_files(tmp_path, capsys):
    statuses = []
    for index, (label, data) in enumerate(fuzz_mutants()[:FUZZ_CLI_RUNS]):
        folder = tmp_path / f"mutant{index}"
        folder.mkdir()
        path = folder / "task.toml"
        path.write_text(toml_text(data), encoding="utf-8")
        with deadline(30.0):
            status, _ = plan_from_the_command_line(path, folder / "plan.json")
        err = capsys.readouterr().err
        assert "Traceback" not in err, (label, err)
        if status == 2:
            assert len(err.splitlines()) == 1 and err.startswith(f"error: {path}: "), (label, err)
        statuses.append(status)
    assert statuses.count(2) >= FUZZ_CLI_RUNS // 3 and len(statuses) - statuses.count(2) >= 3, statuses


def _with(path: Path, key: tuple, value) -> dict:
    data = base_task(path)
    _at(data, key[:-1])[key[-1]] = value
    return data


def _replace_object(path: Path, **shape) -> dict:
    data = base_task(path)
    data["object"].pop("box")
    data["object"].update(shape)
    return data


@pytest.mark.parametrize("data", [
    pytest.param(_with(P1, ("gravity",), 10**400), id="integer gravity 1e400"),
    pytest.param(_with(P1, ("start", "q"), [10**400, 0.5, 0.0]), id="integer start x 1e400"),
    pytest.param(_with(P1, ("object", "box"), [1e-10, 1.0]), id="object box side 1e-10"),
    pytest.param(_with(P1, ("object", "box"), [1e-8, 0.01]), id="object box area 1e-10"),
    pytest.param(_with(P1, ("obstacles", 0, "box"), [-1.0, -1.0, -1.0 + 1e-10, 0.0]), id="obstacle box side 1e-10"),
    pytest.param(_replace_object(P1, vertices=[[-0.5, 0.0], [0.5, 0.0], [0.0, 1.5e-9]]), id="object sliver"),
])
def test_degenerate_values_are_problem_errors(data):
    with pytest.raises(ProblemError):
        parse_problem(data, "degenerate.toml")


# -- QP solver faults ----------------------------------------------------------------------------------------------

FAULT_TIME_LIMIT = 0.3
"""Seconds: a faulty backend makes every run end by the time limit, and these tests only ask how it ends."""


def test_a_qp_backend_that_never_answers_leaves_the_problem_unsolved(p1, monkeypatch):
    calls = []

    def no_answer(qp):
        calls.append(qp)
        return None

    monkeypatch.setitem(qp._BACKENDS, qp.DEFAULT_SOLVER, no_answer)
    started = time.perf_counter()
    result = assert_clean_plan(p1, FAULT_TIME_LIMIT)
    assert time.perf_counter() - started <= FAULT_TIME_LIMIT + 1.0
    assert calls  # the planner asked the default backend, the one patched here
    assert result.status != "Exact solution"
    assert not result.trajectory.solved


def test_a_raising_qp_backend_gives_a_status_not_an_exception(p1, monkeypatch):
    def explode(qp):
        raise RuntimeError("QP backend exploded")

    monkeypatch.setitem(qp._BACKENDS, qp.DEFAULT_SOLVER, explode)
    with deadline(FAULT_TIME_LIMIT + 10.0):
        result = plan(p1, time_limit=FAULT_TIME_LIMIT)
    assert result.status in ("Crash", "Timeout", "Approximate solution")
    assert not result.trajectory.solved
    assert verify(p1, result.trajectory).valid


def test_a_qp_backend_failing_every_other_call_terminates_with_a_verified_result(p1, monkeypatch):
    real = qp.backend(qp.DEFAULT_SOLVER)
    calls = []

    def flaky(qp):
        calls.append(qp)
        return None if len(calls) % 2 else real(qp)

    monkeypatch.setitem(qp._BACKENDS, qp.DEFAULT_SOLVER, flaky)
    started = time.perf_counter()
    assert_clean_plan(p1, FAULT_TIME_LIMIT)
    assert time.perf_counter() - started <= FAULT_TIME_LIMIT + 1.0
    assert len(calls) >= 2


# -- degenerate geometry and a start that cannot move ------------------------------------------------------------

def vertical_task(name: str, box, obstacles, start, goal, *, bounds=((-3.0, 3.0), (-1.0, 4.0)), gravity=10.0,
                  fingers=None) -> dict:
    return {"name": name, "plane": "vertical", "gravity": gravity, "object": {"box": list(box), "mu": 0.3},
            "fingers": fingers or {"count": 2, "mu": 0.8, "max_normal_force": 15.0},
            "obstacles": [{"box": list(b)} for b in obstacles], "start": {"q": list(start)},
            "goal": {"q": list(goal), "tolerance": [0.2, 0.2, 0.2]},
            "bounds": {"x": list(bounds[0]), "y": list(bounds[1])}}


FLOOR = (-5.0, -1.0, 5.0, 0.0)
STEP_DOWN = ((-5.0, -1.0, 0.0, 0.0), (0.0, -2.0, 5.0, -1.0))    # upper floor ending at the corner (0, 0), lower floor


@pytest.mark.parametrize("data", [
    pytest.param(vertical_task("thin", (2.0, 0.01), [FLOOR], (0.0, 0.005, 0.0), (1.5, 0.005, 0.0)),
                 id="a 2 x 0.01 blade on the floor"),
    pytest.param(vertical_task("corner", (1.0, 1.0), STEP_DOWN, (-0.5, 0.5, 0.0), (1.5, -0.5, 0.0)),
                 id="a box whose corner is exactly on the step corner"),
    pytest.param(vertical_task("slot", (1.0, 1.0), [FLOOR, (-3.0, 0.0, -0.5, 3.0), (0.5, 0.0, 3.0, 3.0)],
                               (0.0, 0.5, 0.0), (0.0, 2.5, 0.0)),
                 id="a box between two walls with no gap"),
])
def test_degenerate_geometry_plans_cleanly(data):
    assert_clean_plan(parse_problem(data, f"{data['name']}.toml"), 0.5)


def test_a_start_that_cannot_move_is_reported_unsolved():
    # One finger of 0.01 against a weight of 1000 on a floor with friction: nothing can push, lift or tip the box.
    data = vertical_task("stuck", (1.0, 1.0), [FLOOR], (0.0, 0.5, 0.0), (0.0, 2.0, 0.0), gravity=1000.0,
                         fingers={"count": 1, "mu": 0.8, "max_normal_force": 0.01})
    problem = parse_problem(data, "stuck.toml")
    result = assert_clean_plan(problem, 0.5)
    assert not result.trajectory.solved
    assert result.status != "Exact solution"
    assert all(step.q == tuple(problem.start) for step in result.trajectory.steps)


# -- numerically extreme but accepted tasks ------------------------------------------------------------------------

@pytest.mark.parametrize("key, value", [(("fingers", "mu"), 1e10), (("object", "mu"), 1e15), (("gravity",), 1e160)])
def test_absurd_magnitudes_are_problem_errors(key, value):
    with pytest.raises(ProblemError, match=re.escape(".".join(key))):
        parse_problem(_with(P1, key, value), "p1_extreme.toml")


def test_the_largest_accepted_friction_gives_a_verified_plan():
    problem = parse_problem(_with(P1, ("fingers", "mu"), 100.0), "p1_mu.toml")
    assert_clean_plan(problem, 5.0, max_nodes=20)


def test_a_heavy_object_on_a_rough_table_gives_a_status_not_an_exception():
    data = _with(P7, ("object", "support_mu"), 100.0)
    data["gravity"] = 1e6
    assert_clean_plan(parse_problem(data, "p7_support.toml"), 0.3, max_nodes=20)


# -- time limits ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_the_time_limit_holds(path):
    problem = load_problem(path)
    started = time.perf_counter()
    with deadline(10.0):
        result = plan(problem, time_limit=0.2)  # the limit bounds the search and the simplification together
    assert time.perf_counter() - started <= 1.2
    trajectory = result.trajectory
    assert trajectory.planning_time_s <= 0.3
    assert trajectory.planning_time_s + (trajectory.simplification_time_s or 0.0) <= 0.4


def test_very_many_fingers_are_a_problem_error():
    with pytest.raises(ProblemError, match="fingers.count"):
        parse_problem(_with(P2, ("fingers", "count"), 100_000), "p2_many.toml")


def test_the_time_limit_holds_with_the_most_fingers():
    problem = parse_problem(_with(P2, ("fingers", "count"), 32), "p2_many.toml")
    started = time.perf_counter()
    with deadline(2.0):
        plan(problem, time_limit=0.3, simplify=False)
    assert time.perf_counter() - started <= 1.0


# -- determinism across processes ----------------------------------------------------------------------------------

PLAN_SCRIPT = """
import sys
from cmg_ompl.api import plan
from cmg_ompl.loader import load_problem
result = plan(load_problem(sys.argv[1]), seed=3, time_limit=20.0)
open(sys.argv[2], "w", encoding="utf-8").write(result.trajectory.to_json())
"""


def test_the_same_seed_gives_the_same_plan_in_two_processes(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    plans = []
    for run in range(2):
        out = tmp_path / f"run{run}.json"
        subprocess.run([sys.executable, "-c", PLAN_SCRIPT, str(P2), str(out)], env=env, check=True,
                       capture_output=True, timeout=60)
        data = json.loads(out.read_text(encoding="utf-8"))
        assert data.pop("planning_time_s") > 0.0
        data.pop("simplification_time_s", None)
        plans.append(data)
    assert plans[0]["solved"]
    assert plans[0] == plans[1]


# -- atomic --out ----------------------------------------------------------------------------------------------------

def _fail_halfway_through_the_write(monkeypatch):
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, handle):
            self.handle = handle

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()
            return False

        def write(self, text):
            self.handle.write(text[: len(text) // 2])
            self.handle.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fdopen", lambda *args, **kwargs: HalfWriter(real_fdopen(*args, **kwargs)))


def _fail_the_rename(monkeypatch):
    def refuse(src, dst, **kwargs):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(os, "replace", refuse)


@pytest.mark.parametrize("sabotage", [_fail_halfway_through_the_write, _fail_the_rename],
                         ids=["write fails halfway", "rename fails"])
def test_a_failing_out_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch, sabotage):
    out = tmp_path / "plan.json"
    out.write_text('{"format": "cmg-ompl-trajectory/1", "previous": "plan"}\n', encoding="utf-8")
    before = out.read_bytes()
    sabotage(monkeypatch)
    try:
        status = main(["plan", str(P2), "--time-limit", "20", "--out", str(out)])
    except OSError:
        status = None       # the write error may propagate; what this test checks is the folder
    monkeypatch.undo()
    assert status != 0
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]
