"""The cmg-ompl command line: main() in-process, plus `python -m cmg_ompl` and a benchmark script in subprocesses."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import cmg_ompl
from cmg_ompl.cli import main
from cmg_ompl.trajectory import FORMAT, Trajectory
from conftest import PROBLEM_FILES, REPO, problem_file

P1, P2, P3 = (str(problem_file(name)) for name in ("p1", "p2", "p3"))
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def error_line(capsys) -> str:
    """The single line main() wrote to stderr (asserts there is exactly one, starting 'error: ')."""
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def run_module(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "cmg_ompl", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=60)


@pytest.fixture(scope="module")
def p2_plan(tmp_path_factory) -> Path:
    """A solved P2 plan file."""
    folder = tmp_path_factory.mktemp("p2_plan")
    out = folder / "p2.json"
    assert main(["plan", P2, "--seed", "0", "--time-limit", "20", "--out", str(out)]) == 0
    return out


def write_bad_trajectory(p2_plan: Path, folder: Path, fault: str) -> Path:
    data = json.loads(p2_plan.read_text())
    if fault == "format":
        data["format"] = "cmg-ompl-trajectory/0"
    elif fault == "steps":
        del data["steps"]
    elif fault == "nan":
        data["steps"][0]["q"][0] = float("nan")
    path = folder / f"bad_{fault}.json"
    path.write_text(json.dumps(data))        # json.dumps writes NaN as the bare token NaN
    return path


# -- help ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("argv, words", [
    (["--help"], ["usage", "show", "plan", "plot", "animate"]),
    (["show", "--help"], ["usage", "PROBLEM.toml", "--plot"]),
    (["plan", "--help"], ["usage", "--seed", "--time-limit", "--max-nodes", "--out", "--plot", "Exit 0"]),
])
def test_help_exits_zero_and_explains(capsys, argv, words):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for word in words:
        assert word in out


def test_module_help_in_a_subprocess(tmp_path):
    result = run_module("--help", cwd=tmp_path)
    assert result.returncode == 0
    assert "usage: cmg-ompl" in result.stdout
    assert "plan" in result.stdout


def test_no_command_exits_two(capsys):
    assert main([]) == 2
    error_line(capsys)


# -- show ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("problem", PROBLEM_FILES, ids=lambda p: p.stem)
def test_show_writes_a_png(tmp_path, capsys, problem):
    out = tmp_path / f"{problem.stem}.png"
    assert main(["show", str(problem), "--plot", str(out)]) == 0
    assert out.read_bytes().startswith(PNG_MAGIC)
    assert str(out) in capsys.readouterr().out


def bad_problem(tmp_path: Path, kind: str) -> tuple[Path, str]:
    """A faulty task file and the key its error message must name."""
    text = Path(P1).read_text()
    path = tmp_path / f"{kind}.toml"
    if kind == "missing_key":
        path.write_text("\n".join(line for line in text.splitlines() if not line.startswith("plane")))
        return path, "plane"
    if kind == "syntax":
        path.write_text(text.replace("gravity = 10.0", "gravity = = 10.0"))
        return path, "(toml)"
    return path, "(file)"              # missing: never written


@pytest.mark.parametrize("kind", ["missing_key", "syntax", "missing_file"])
def test_show_bad_file_exits_two_with_one_line(tmp_path, capsys, kind):
    path, key = bad_problem(tmp_path, kind)
    out = tmp_path / "out.png"
    assert main(["show", str(path), "--plot", str(out)]) == 2
    line = error_line(capsys)
    assert re.fullmatch(rf"error: {re.escape(str(path))}: {re.escape(key)}: .+", line), line
    assert not out.exists()


def test_show_bad_file_in_a_subprocess(tmp_path):
    path, _ = bad_problem(tmp_path, "missing_key")
    result = run_module("show", str(path), "--plot", str(tmp_path / "out.png"), cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0] == f"error: {path}: plane: missing required key"


def test_show_unsupported_picture_format_exits_two(tmp_path, capsys):
    assert main(["show", P1, "--plot", str(tmp_path / "out.xyz")]) == 2
    assert ".png" in error_line(capsys)


def test_animate_needs_a_gif_name(tmp_path, capsys):
    assert main(["animate", P2, str(tmp_path / "plan.json"), "-o", str(tmp_path / "x.png")]) == 2
    assert ".gif" in error_line(capsys)


# -- plan ----------------------------------------------------------------------------------------------------


def test_plan_p1_writes_trajectory_and_picture(tmp_path, capsys):
    out, picture = tmp_path / "x.json", tmp_path / "x.png"
    assert main(["plan", P1, "--seed", "0", "--time-limit", "20", "--out", str(out), "--plot", str(picture)]) == 0
    stdout = capsys.readouterr().out
    assert "p1_move_pivot: solved" in stdout
    assert picture.read_bytes().startswith(PNG_MAGIC)
    text = out.read_text()
    assert json.loads(text)["format"] == FORMAT == "cmg-ompl-trajectory/1"
    trajectory = Trajectory.from_json(text, source=str(out))
    assert trajectory.solved
    assert trajectory.seed == 0
    assert trajectory.problem == "p1_move_pivot"
    assert trajectory.steps[0].q == pytest.approx((3.0, 0.5, 0.0))


def test_plan_node_cap_exits_one_and_still_writes(tmp_path, capsys):
    out = tmp_path / "p3.json"
    assert main(["plan", P3, "--max-nodes", "1", "--no-restarts", "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "NOT solved" in printed
    assert "stopped at the node cap (--max-nodes 1); a larger one searches further" in printed
    assert json.loads(out.read_text())["stats"]["trees"] == 1
    data = json.loads(out.read_text())
    assert data["solved"] is False
    assert data["format"] == FORMAT
    assert not Trajectory.from_json(out.read_text()).solved


@pytest.mark.parametrize("extra, words", [
    (["--time-limit", "-1"], ["--time-limit", "(0, 1e+06]"]),
    (["--time-limit", "abc"], ["--time-limit", "abc"]),
    (["--time-limit", "nan"], ["--time-limit"]),
    (["--max-nodes", "0"], ["--max-nodes", ">= 1"]),
    (["--max-nodes", "2.5"], ["--max-nodes"]),
    (["--seed", "-3"], ["--seed"]),
    (["--frobnicate"], ["--frobnicate"]),
])
def test_plan_bad_arguments_exit_two(capsys, extra, words):
    assert main(["plan", P1, *extra]) == 2
    line = error_line(capsys)
    for word in words:
        assert word in line


@pytest.mark.parametrize("option", ["--out", "--plot", "--gif", "--tree"])
def test_plan_output_into_missing_folder_exits_two(tmp_path, capsys, option):
    target = tmp_path / "no_such_folder" / "x.out"
    assert main(["plan", P1, option, str(target)]) == 2
    line = error_line(capsys)
    assert option in line and "folder" in line
    assert not target.parent.exists()


def test_plan_output_onto_a_folder_exits_two(tmp_path, capsys):
    assert main(["plan", P1, "--out", str(tmp_path)]) == 2
    error_line(capsys)


def test_plan_infinite_time_limit_is_rejected(tmp_path, capsys):
    assert main(["plan", P1, "--time-limit", "inf", "--max-nodes", "200"]) == 2
    assert "time-limit" in error_line(capsys)


def test_plan_json_has_the_usual_file_mode(tmp_path):
    """write_atomic goes through mkstemp (mode 0600); the file must still get the umask's mode like the PNG."""
    out, picture = tmp_path / "x.json", tmp_path / "x.png"
    assert main(["plan", P3, "--max-nodes", "1", "--no-restarts", "--out", str(out), "--plot", str(picture)]) == 1
    assert out.stat().st_mode & 0o777 == picture.stat().st_mode & 0o777


# -- plot and animate ---------------------------------------------------------------------------------------


def test_plot_writes_a_png(p2_plan, tmp_path, capsys):
    out = tmp_path / "plot.png"
    assert main(["plot", P2, str(p2_plan), "-o", str(out)]) == 0
    assert out.read_bytes().startswith(PNG_MAGIC)
    assert str(out) in capsys.readouterr().out


def test_animate_writes_a_gif(p2_plan, tmp_path, capsys):
    out = tmp_path / "plan.gif"
    assert main(["animate", P2, str(p2_plan), "-o", str(out), "--fps", "20"]) == 0
    assert out.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert str(out) in capsys.readouterr().out


@pytest.mark.parametrize("command, suffix", [("plot", "png"), ("animate", "gif")])
@pytest.mark.parametrize("fault, key", [("format", "format"), ("steps", "steps"), ("nan", "steps[0].q")])
def test_bad_trajectory_file_exits_two(p2_plan, tmp_path, capsys, command, suffix, fault, key):
    bad = write_bad_trajectory(p2_plan, tmp_path, fault)
    out = tmp_path / f"out.{suffix}"
    assert main([command, P2, str(bad), "-o", str(out)]) == 2
    line = error_line(capsys)
    assert line.startswith(f"error: {bad}: {key}: ")
    assert not out.exists()


@pytest.mark.parametrize("command, suffix", [("plot", ".png"), ("animate", ".gif")])
def test_missing_trajectory_file_exits_two(tmp_path, capsys, command, suffix):
    missing = tmp_path / "missing.json"
    assert main([command, P2, str(missing), "-o", str(tmp_path / f"out{suffix}")]) == 2
    assert error_line(capsys).startswith(f"error: {missing}: (file): ")


def test_plot_bad_problem_exits_two(p2_plan, tmp_path, capsys):
    path, key = bad_problem(tmp_path, "syntax")
    assert main(["plot", str(path), str(p2_plan), "-o", str(tmp_path / "out.png")]) == 2
    assert error_line(capsys).startswith(f"error: {path}: {key}: ")


def test_verify_exit_status_tells_a_complete_plan_from_one_that_stops_short(p2_plan, tmp_path, capsys):
    assert main(["verify", P2, str(p2_plan)]) == 0
    assert "VALID" in capsys.readouterr().out
    short = tmp_path / "p3.json"
    assert main(["plan", P3, "--max-nodes", "1", "--no-restarts", "--out", str(short)]) == 1
    capsys.readouterr()
    assert main(["verify", P3, str(short)]) == 1
    assert "valid, but it stops short of the goal" in capsys.readouterr().out


def test_plan_from_a_start_nothing_can_move_does_not_ask_for_more_time(tmp_path, capsys):
    # one finger of 0.01 against a weight of 1000: the tree stays the start alone
    task = Path(P1).read_text().replace("gravity = 10.0", "gravity = 1000.0")
    task = re.sub(r"max_normal_force = [0-9.]+", "max_normal_force = 0.01", task)
    path = tmp_path / "stuck.toml"
    path.write_text(task)
    assert main(["plan", str(path), "--time-limit", "0.5"]) == 1
    printed = capsys.readouterr().out
    assert "no extension moved the object from the start" in printed
    assert "a larger one searches further" not in printed

def test_plan_loads_no_library_it_does_not_use(tmp_path):
    """matplotlib, scipy and qpsolvers each take a large share of a second to import; plan without pictures and
    with the default solver needs none of them."""
    code = ("import sys; from cmg_ompl.cli import main; status = main(['plan', sys.argv[1]]); "
            "print(status, [name for name in ('matplotlib', 'scipy', 'qpsolvers') if name in sys.modules])")
    result = subprocess.run([sys.executable, "-c", code, P1], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(REPO)),
                            capture_output=True, text=True, timeout=60)
    assert result.stdout.splitlines()[-1] == "0 []", result.stdout + result.stderr



# -- version and the benchmark scripts -----------------------------------------------------------------------


def pyproject_version() -> str:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]


def test_version_in_a_subprocess(tmp_path):
    result = run_module("--version", cwd=tmp_path)
    assert result.returncode == 0
    assert result.stdout.strip() == f"cmg-ompl {pyproject_version()}"


def test_version_falls_back_to_pyproject(monkeypatch):
    def not_installed(name: str) -> str:
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    assert cmg_ompl._version() == pyproject_version()


def test_a_benchmark_runs_as_a_file():
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    result = subprocess.run([sys.executable, "benchmarks/table1.py", "--help"], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout


# -- the edges: a closed stdout, interruption -------------------------------------------------------------------


def run_with_stdout_closed(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python -m cmg_ompl ARGS | head -0`: the reader of stdout is gone before the command writes to it."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen([sys.executable, "-m", "cmg_ompl", *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    process.stdout.close()
    stderr = process.stderr.read()
    process.stderr.close()
    return subprocess.CompletedProcess(process.args, process.wait(timeout=120), None, stderr)


def test_a_closed_stdout_keeps_the_files_and_the_exit_status_of_every_verb(tmp_path):
    out = tmp_path / "p1.json"
    planned = run_with_stdout_closed("plan", P1, "--time-limit", "20", "--out", str(out), cwd=tmp_path)
    assert (planned.returncode, planned.stderr) == (0, "")
    assert Trajectory.from_json(out.read_text(), source=str(out)).solved
    verified = run_with_stdout_closed("verify", P1, str(out), cwd=tmp_path)
    assert (verified.returncode, verified.stderr) == (0, "")
    helped = run_with_stdout_closed("plan", "--help", cwd=tmp_path)
    assert (helped.returncode, helped.stderr) == (0, "")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_plan_writes_the_best_plan_so_far_and_exits_128_plus_it(tmp_path, capsys, signum):
    # P1 with fingers too weak to push the block (0.01 N against 3 N of floor friction): no tree can solve it, so
    # restarts go on until the 600 s limit and only the signal ends the run, however fast the machine
    task = tmp_path / "weak.toml"
    task.write_text(Path(P1).read_text().replace("max_normal_force = 6.0", "max_normal_force = 0.01"))
    out = tmp_path / "weak.json"
    out.write_text('{"previous": "plan"}\n')
    timer = threading.Timer(2.0, os.kill, (os.getpid(), signum))
    timer.start()
    try:
        status = main(["plan", str(task), "--time-limit", "600", "--out", str(out)])
    finally:
        timer.cancel()
    assert status == 128 + signum
    printed = capsys.readouterr().out
    assert f"interrupted by {signal.Signals(signum).name}: the best plan so far, unsolved" in printed
    assert "a larger one searches further" not in printed
    trajectory = Trajectory.from_json(out.read_text(), source=str(out))
    assert not trajectory.solved and trajectory.planning_time_s < 60.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["weak.json", "weak.toml"]


def test_plan_refuses_a_goal_at_rest_in_mid_air_before_planning(tmp_path, capsys):
    task = Path(P1).read_text().replace("tolerance = [0.2, 0.2, 0.2]", "tolerance = [0.2, 0.2, 0.2]\nat_rest = true")
    task = task.replace("q = [0.7071067811865476, 0.7071067811865476, -0.7853981633974483]", "q = [2.0, 3.0, 0.0]")
    path, out = tmp_path / "mid_air.toml", tmp_path / "mid_air.json"
    path.write_text(task)
    assert main(["plan", str(path), "--out", str(out)]) == 2
    line = error_line(capsys)
    assert line.startswith(f"error: {path}: goal.at_rest: no pose of the goal region comes within contact distance")
    assert not out.exists()


def test_an_origin_far_from_the_centroid_is_a_warning_on_stderr_that_blocks_nothing(tmp_path, capsys):
    task = Path(P1).read_text().replace("box = [1.0, 1.0]", "vertices = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], "
                                        "[0.0, 1.0]]").replace("q = [3.0, 0.5, 0.0]", "q = [2.5, 0.0, 0.0]")
    path, picture = tmp_path / "corner.toml", tmp_path / "corner.png"
    path.write_text(task)
    assert main(["show", str(path), "--plot", str(picture)]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith(f"warning: {path}: object: the object's origin, its centre of mass, is 0.707 ")
    assert len(captured.err.splitlines()) == 1
    assert picture.read_bytes().startswith(PNG_MAGIC)
