"""The `cmg-ompl` command: show a task, plan it, verify, draw or animate a plan.

Exit status: 0 success (a plan found / a plan valid), 1 not solved or invalid, 2 bad input (one line on stderr),
130 or 143 interrupted by SIGINT or SIGTERM. Output files are written before anything is printed, and a closed stdout
(`| head -1`) changes no file and no exit status.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import signal
import sys
import threading
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, TextIO

from .atomic import write_atomic
from .errors import ProblemError, ProblemWarning
from .problem import Problem
from .settings import MAX_TIME_LIMIT, Interval, add_arguments, given
from .sweep import parse_seeds
from .trajectory import Trajectory, TrajectoryError

if TYPE_CHECKING:
    from .sweep import Progress as SweepProgress


class UsageError(Exception):
    """A bad command-line argument."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM where the command cannot finish its work first: it ends with status 128 + signum. A
    BaseException, as KeyboardInterrupt is: no `except Exception` on the way (the planner's solve) may swallow it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def _signals_stop(first_stops: bool) -> Iterator[list[int]]:
    """SIGINT and SIGTERM within the block: with first_stops, the first only joins the yielded list (the block
    polls it and winds up, keeping its work) and a second raises Interrupted; else each raises Interrupted. Off the
    main thread (no signal handlers there) the list stays empty."""
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def handler(signum, frame) -> None:
        if caught or not first_stops:
            raise Interrupted(signum)
        caught.append(signum)

    previous = {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for signum, action in previous.items():
            signal.signal(signum, action)


class _PipeSafe:
    """A text stream (stdout) that, once its reader is gone (a closed pipe), discards what is written to it: the
    command goes on and ends with its own exit status."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.gone = False

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                self.stream.write(text)
                self.stream.flush()
            except BrokenPipeError:
                self.gone = True
                devnull = os.open(os.devnull, os.O_WRONLY)  # the interpreter's last flush goes there, not to the pipe
                os.dup2(devnull, self.stream.fileno())
                os.close(devnull)
        return len(text)

    def flush(self) -> None:
        self.write("")

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


class _Version(argparse.Action):
    """--version: print the version and exit; the version is looked up only then."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show the version and exit")

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from . import __version__

        print(f"{parser.prog} {__version__}")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are UsageErrors and which takes no abbreviated flags (sweep's --seed would
    otherwise pass for --seeds)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, allow_abbrev=False, **kwargs)

    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message}")


def _pixels(text: str) -> tuple[int, int]:
    """'800x600' -> (800, 600)."""
    width, _, height = text.lower().partition("x")
    try:
        size = int(width), int(height)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 800x600, got {text!r}") from None
    if not all(16 <= n <= 10000 for n in size):
        raise argparse.ArgumentTypeError(f"each side must be 16 to 10000 pixels, got {text}")
    return size


def _add_picture_size(parser: argparse.ArgumentParser, default: str) -> None:
    """--size and --dpi of a picture whose default size is `default`."""
    parser.add_argument("--size", type=_pixels, metavar="WxH",
                        help=f"picture size in pixels, the layout scaled to it (default {default})")
    parser.add_argument("--dpi", type=Interval(10, 1000, integer=True).parse,
                        help="dots per inch: alone it scales the whole picture; with --size it sets the text size")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="cmg-ompl", description="Contact-mode guided planning for quasistatic dexterous "
                     "manipulation in 2D (Cheng et al., ICRA 2021) as an OMPL planner.")
    parser.add_argument("--version", action=_Version)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    show = commands.add_parser("show", help="draw a task: environment, start, goal, workspaces",
                               description="Draw the environment, the object at the start (green) and the goal "
                               "(red), forbidden finger edges, finger workspaces and the sampling bounds.")
    show.add_argument("problem", metavar="PROBLEM.toml", help="the task file")
    show.add_argument("--plot", metavar="OUT.png", required=True, help="the picture to write")

    plan = commands.add_parser("plan", help="plan a task and write the trajectory and a picture",
                               description="Plan with CMGPlanner (or CMGRandomTree) through OMPL's SimpleSetup. "
                               "Exit 0 solved, 1 not solved within the limits, 2 bad input, 130 or 143 "
                               "interrupted by SIGINT or SIGTERM (the best plan so far written, unsolved).")
    plan.add_argument("problem", metavar="PROBLEM.toml", help="the task file")
    add_arguments(plan.add_argument_group("planner parameters (a flag given wins over the task file's [planner] "
                                          "value, which wins over the default)"))
    plan.add_argument("--out", metavar="PLAN.json", help="write the trajectory here (also when unsolved)")
    plan.add_argument("--plot", metavar="PLAN.png", help="draw the plan here")
    plan.add_argument("--gif", metavar="PLAN.gif", help="animate the plan here")
    plan.add_argument("--tree", metavar="TREE.png", help="draw the explored tree here (and into --html's page)")
    plan.add_argument("--html", metavar="PLAN.html", help="write the interactive viewer page here (cmg-ompl view)")
    plan.add_argument("--quiet", action="store_true",
                      help="no live progress line on stderr (shown on a terminal once a run lasts 1 s)")

    sweep = commands.add_parser("sweep", help="plan many tasks and seeds on Dask, every plan verified",
                                description="Plan every task with every seed on a Dask cluster (a local one of "
                                "--jobs processes, or --scheduler's), verify each plan, and write DIR/<task>-s<seed>"
                                ".json and DIR/summary.csv. A rerun into the same DIR skips the runs already done "
                                "with the same task and parameters. Exit 0 when every run finished (solved or not), "
                                "1 when a run crashed, 2 bad input (nothing is run), 130 or 143 interrupted (the "
                                "runs finished are kept; the same command resumes).")
    sweep.add_argument("tasks", nargs="+", metavar="TASK.toml", help="the task files, each with its own name")
    sweep.add_argument("--seeds", type=parse_seeds, required=True, metavar="A-B", help="e.g. 0-99 or 0,3,5")
    add_arguments(sweep.add_argument_group("planner parameters, for every run (a flag given wins over each task "
                                           "file's [planner] value, which wins over the default)"),
                  exclude=("seed",))
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=Interval(1, integer=True).parse, metavar="N",
                       help="worker processes of the local cluster (default: the number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    sweep.add_argument("--out", metavar="DIR", required=True, help="the folder for the plans and summary.csv")

    verify = commands.add_parser("verify", help="check a plan file's physics independently of the planner",
                                 description="Recompute contacts from geometry and check every step: start and "
                                 "goal, equilibrium at the first and the last pose (and at rest, where the goal "
                                 "says so), penetration, jumps, finger placements, fixed fingers, relocation "
                                 "equilibrium and quasistatic feasibility. Exit 0 valid and reaching the goal, 1 "
                                 "invalid or stopping short of the goal, 2 bad input.")
    verify.add_argument("problem", metavar="PROBLEM.toml")
    verify.add_argument("trajectory", metavar="PLAN.json")

    plot = commands.add_parser("plot", help="draw a plan file", description="Draw a trajectory file like the "
                               "paper's Fig. 4.")
    plot.add_argument("problem", metavar="PROBLEM.toml")
    plot.add_argument("trajectory", metavar="PLAN.json")
    plot.add_argument("-o", "--out", metavar="OUT.png", required=True)
    _add_picture_size(plot, "700x550")

    animate = commands.add_parser("animate", help="animate a plan file as a GIF",
                                  description="Animate a trajectory file (object, fingers with forces, contacts "
                                  "coloured by mode).")
    animate.add_argument("problem", metavar="PROBLEM.toml")
    animate.add_argument("trajectory", metavar="PLAN.json")
    animate.add_argument("-o", "--out", metavar="OUT.gif", required=True)
    animate.add_argument("--fps", type=Interval(1, integer=True).parse, default=10,
                         help="frames per second (default 10)")
    _add_picture_size(animate, "640x512")
    _add_simplify(commands)
    _add_benchmark(commands)
    _add_view(commands)
    return parser


PICTURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def _output_ok(path: str | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """A UsageError unless path can be written: its folder exists, it is no folder, its suffix fits."""
    if path is None:
        return
    target = Path(path)
    if not target.resolve().parent.is_dir():
        raise UsageError(f"{option} {path}: the folder does not exist")
    if target.is_dir():
        raise UsageError(f"{option} {path}: is a folder, expected a file name")
    if suffixes and target.suffix.lower() not in suffixes:
        raise UsageError(f"{option} {path}: expected a file name ending in {' or '.join(suffixes)}")


def _load_trajectory(path: str) -> Trajectory:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise TrajectoryError(f"{path}: (file): cannot read: {error}") from None
    return Trajectory.from_json(text, source=path)


def _show(args) -> int:
    from .plot import draw_problem
    from .loader import load_problem

    _output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    draw_problem(problem, args.plot)
    print(f"wrote {args.plot}")
    return 0


def _plan(args) -> int:
    from .api import plan
    from .loader import load_problem
    from .progress import ProgressLine
    from .verifier import verify

    _output_ok(args.out, "--out")
    _output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    _output_ok(args.gif, "--gif", (".gif",))
    _output_ok(args.tree, "--tree", PICTURE_SUFFIXES)
    _output_ok(args.html, "--html", HTML_SUFFIXES)
    problem = load_problem(args.problem)
    line = None if args.quiet or not sys.stderr.isatty() else ProgressLine(sys.stderr)
    with _signals_stop(first_stops=True) as caught:
        try:
            result = plan(problem, progress=line, should_stop=lambda: bool(caught), **given(args))
        finally:
            if line is not None:
                line.clear()
        trajectory = result.trajectory
        if args.out:
            write_atomic(args.out, trajectory.to_json())
        started = time.perf_counter()
        report = verify(problem, trajectory)
        checked = time.perf_counter() - started
        written = [args.out] if args.out else []
        written += _draw(problem, trajectory, args, result)
        if args.html:
            from .viewer import write_html

            write_html(problem, trajectory, args.html, report, (result.poses, result.parents) if args.tree else None)
            written.append(args.html)
    stats = trajectory.stats()
    margin = trajectory.min_stability_margin
    margin_text = "" if margin is None else f" | min stability margin {margin:.3f}"
    print(f"{problem.name}: {'solved' if trajectory.solved else 'NOT solved'} in {trajectory.planning_time_s:.2f} s"
          f" | trees {stats['trees']} | tree nodes {stats['tree_nodes']} | path nodes {stats['path_nodes']}"
          f" | contact modes {stats['contact_modes_in_path']} | relocations {stats['finger_relocations']}"
          f"{margin_text} | status {result.status}")
    if trajectory.unsimplified is not None:
        print(_simplified_text(trajectory))
    if caught:
        print(f"interrupted by {signal.Signals(caught[0]).name}: the best plan so far, "
              f"{'solved' if trajectory.solved else 'unsolved'}")
    elif result.stopped_by is not None:
        print(_stop_text(result))
    print(f"verifier: {report.verdict} ({report.steps_checked} steps checked in {checked:.2f} s)")
    if not report.valid:
        print(report.summary())
    for path in written:
        print(f"wrote {path}")
    if caught:
        return 128 + caught[0]
    return 0 if trajectory.solved and report.valid else 1


def _simplified_text(trajectory) -> str:
    """The simplification's counts, raw -> simplified, and its time."""
    raw = trajectory.unsimplified
    return (f"simplified in {trajectory.simplification_time_s:.2f} s: contact modes {raw['contact_modes_in_path']} -> "
            f"{trajectory.contact_modes_in_path} | distinct contact states {raw['distinct_contact_states']} -> "
            f"{trajectory.distinct_contact_states} | relocations {raw['finger_relocations']} -> "
            f"{trajectory.finger_relocations} | steps {raw['steps']} -> {len(trajectory.steps)}")


def _stop_text(result) -> str:
    """Which limit stopped an unsolved run, and whether a larger one can help: not when nothing ever moved the
    object from the start (the tree is the start alone), which more time or nodes would only repeat."""
    limit = (f"the node cap (--max-nodes {result.settings['max_nodes']})" if result.stopped_by == "max_nodes"
             else f"the time limit (--time-limit {result.limits.time_limit:g})")
    if len(result.poses) == 1:
        return (f"stopped at {limit}: no extension moved the object from the start; check the fingers' count, "
                f"friction and force limit against the weight")
    return f"stopped at {limit}; a larger one searches further"


def _draw(problem, trajectory, args, result) -> list[str]:
    """Write the pictures plan's flags ask for; returns their paths."""
    if not (args.plot or args.gif or args.tree):
        return []
    from . import plot  # matplotlib: most of a second to import

    if args.plot:
        plot.draw_plan(problem, trajectory, args.plot)
    if args.gif:
        plot.animate(problem, trajectory, args.gif)
    if args.tree:
        stats = trajectory.stats()
        plot.draw_tree(problem, result.poses, result.parents, result.path_indices, args.tree,
                       waypoints=len(result.poses) - stats["tree_nodes"], plan_path_nodes=stats["path_nodes"])
    return [path for path in (args.plot, args.gif, args.tree) if path]


def _verify(args) -> int:
    from .loader import load_problem
    from .verifier import verify

    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    report = verify(problem, trajectory)
    print(report.summary())
    return 0 if report.complete else 1


def _sweep(args) -> int:
    from .sweep import make_runs, pending, quiet_dask, sweep

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out}: is a file, expected a folder")
    if importlib.util.find_spec("distributed") is None:
        raise UsageError("sweep needs Dask distributed: pip install '.[sweep]' in a clone of cmg_ompl "
                         "(or 'cmg-ompl[sweep]' from an index)")
    runs = make_runs([Path(task) for task in args.tasks], args.seeds, None, given(args))
    todo = pending(runs, out)
    if not todo:
        print(f"all {len(runs)} runs are already in {out} with the same tasks and parameters: nothing to run")
    else:
        where = f"the scheduler at {args.scheduler}" if args.scheduler else \
            f"a local cluster of {args.jobs or os.cpu_count()} processes"
        done = f", {len(runs) - len(todo)} of them already in {out}" if len(todo) < len(runs) else ""
        print(f"{len(runs)} runs ({len(args.tasks)} task(s) x {len(args.seeds)} seed(s)){done}; running {len(todo)} "
              f"on {where}")
    quiet_dask()
    finished = []
    try:
        with _signals_stop(first_stops=False):
            rows = sweep(runs, out, jobs=args.jobs, scheduler=args.scheduler,
                         on_progress=_progress_printer(finished))
    except (Interrupted, KeyboardInterrupt) as stop:
        name = stop.args[0] if isinstance(stop, Interrupted) else "SIGINT"
        below_the_bar = "\n" if sys.stderr.isatty() else ""
        print(f"{below_the_bar}interrupted by {name}: {finished[-1] if finished else 0} of {len(todo)} runs finished, "
              f"kept in {out}; the same command resumes the rest", file=sys.stderr)
        return 128 + (stop.signum if isinstance(stop, Interrupted) else signal.SIGINT)
    good = sum(1 for r in rows if str(r["solved"]) == "True" and str(r["valid"]) == "True")
    crashed = [r for r in rows if r["error"]]
    print(f"{good} of {len(rows)} runs solved and verified, {len(crashed)} crashed; wrote {out / 'summary.csv'}")
    for row in crashed:
        print(f"crashed: {row['task']} seed {row['seed']}: {row['error']}", file=sys.stderr)
    return 1 if crashed else 0


def _progress_printer(finished: list[int]):
    """A SweepProgress callback: a line redrawn in place on a terminal, else a line every 5 % of the runs; nothing
    when there is nothing to run. `finished` gets the count of runs done after each call."""
    tty = sys.stderr.isatty()
    shown = []

    def show(progress: SweepProgress) -> None:
        finished.append(progress.done)
        if progress.total == 0:
            return
        step = max(1, progress.total // 20)
        if tty:
            print(f"\r{progress.line()}", end="\n" if progress.done == progress.total else "", file=sys.stderr,
                  flush=True)
        elif progress.done == progress.total or progress.done // step > len(shown):
            shown.append(progress.done)
            print(progress.line(), file=sys.stderr, flush=True)
    return show


def check_matches(problem: Problem, trajectory: Trajectory, source: str) -> None:
    """A TrajectoryError when the plan file was made for another problem."""
    if trajectory.problem != problem.name:
        raise TrajectoryError(f"{source}: problem: the plan is for {trajectory.problem!r}, "
                              f"the task file is {problem.name!r}")


def _plot(args) -> int:
    from .plot import draw_plan
    from .loader import load_problem

    _output_ok(args.out, "--out", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    draw_plan(problem, trajectory, args.out, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _animate(args) -> int:
    from .plot import animate
    from .loader import load_problem

    _output_ok(args.out, "--out", (".gif",))
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    animate(problem, trajectory, args.out, fps=args.fps, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _plan_file_command(commands, name: str, out: str, **texts) -> argparse.ArgumentParser:
    """A subcommand that reads PROBLEM.toml and PLAN.json and writes -o/--out `out`."""
    command = commands.add_parser(name, **texts)
    command.add_argument("problem", metavar="PROBLEM.toml")
    command.add_argument("trajectory", metavar="PLAN.json")
    command.add_argument("-o", "--out", metavar=out, required=True)
    return command


def _add_simplify(commands) -> None:
    simplify = _plan_file_command(commands, "simplify", "OUT.json",
                                  help="shorten a plan file by contact-aware shortcuts",
                                  description="Shortcut a plan under the planner's physics (cmg_ompl.simplify) and "
                                  "write it; the result passes the verifier, else it is the input. Exit 0 valid and "
                                  "reaching the goal, 1 otherwise, 2 bad input.")
    simplify.add_argument("--seed", type=Interval(0, integer=True).parse, help="default: the plan's seed")


def _simplify(args) -> int:
    from .loader import load_problem
    from .simplification import simplify
    from .verifier import verify

    _output_ok(args.out, "--out")
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    result = simplify(problem, trajectory, seed=trajectory.seed if args.seed is None else args.seed)
    write_atomic(args.out, result.to_json())
    report = verify(problem, result)
    print(f"{problem.name}: {_simplified_text(result)}")
    print(f"verifier: {report.verdict} ({report.steps_checked} steps checked)")
    print(f"wrote {args.out}")
    return 0 if report.complete else 1


def _add_benchmark(commands) -> None:
    from .benchmark_configs import DEFAULT_PLANNERS, MEMORY_LIMIT, RUNS, TIME_LIMIT

    bench = commands.add_parser("benchmark", help="race CMG and OMPL's planners on task files (OMPL's benchmark)",
                                description="Run each planner configuration --runs times on each task under OMPL's "
                                "benchmark harness, verify every run's plan, and write the runs into RESULTS.db "
                                "(OMPL's ompl_benchmark_statistics schema, for Planner Arena) and one OMPL log per "
                                "task and limits into --logs. A rerun into the same RESULTS.db adds only the missing runs. With "
                                "--plot, draw RESULTS.db instead. Exit 0 done, 2 bad input (nothing is run).")
    bench.add_argument("tasks", nargs="*", metavar="TASK.toml", help="the task files")
    bench.add_argument("--planners", default=DEFAULT_PLANNERS, metavar="LIST",
                       help=f"configurations as OMPL names with settings (default {DEFAULT_PLANNERS})")
    bench.add_argument("--runs", type=Interval(1, integer=True).parse, default=RUNS, metavar="N",
                       help=f"runs per configuration and task (default {RUNS})")
    bench.add_argument("--time-limit", type=Interval(0.0, MAX_TIME_LIMIT, low_open=True).parse, default=TIME_LIMIT,
                       metavar="SECONDS",
                       help=f"per run (default {TIME_LIMIT:g})")
    bench.add_argument("--memory-limit", type=Interval(0, low_open=True).parse, default=MEMORY_LIMIT, metavar="MB",
                       help=f"per run (default {MEMORY_LIMIT:g})")
    bench.add_argument("--out", metavar="RESULTS.db", help="the SQLite database to fill")
    bench.add_argument("--logs", metavar="DIR", help="write one OMPL benchmark log per task (and limits) here")
    where = bench.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=Interval(1, integer=True).parse, metavar="N",
                       help="run on a local Dask cluster of N processes (default: one run after the other here)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on a running Dask scheduler's cluster")
    bench.add_argument("--plot", metavar="RESULTS.db", help="draw this database (with -o) instead of running")
    bench.add_argument("-o", metavar="OUT.png", dest="picture", help="the picture --plot writes")


def _benchmark(args) -> int:
    if args.plot:
        return _benchmark_plot(args)
    from .benchmarking import benchmark
    from .benchmark_configs import ConfigError, parse_configs
    from .benchmark_db import ResultsError

    if not args.tasks:
        raise UsageError("benchmark: give the task files (or --plot RESULTS.db -o OUT.png)")
    if args.out is None:
        raise UsageError("benchmark: the following argument is required: --out")
    if args.picture:
        raise UsageError("benchmark: -o goes with --plot")
    _output_ok(args.out, "--out")
    if args.logs and Path(args.logs).exists() and not Path(args.logs).is_dir():
        raise UsageError(f"--logs {args.logs}: is a file, expected a folder")
    if (args.jobs or args.scheduler) and importlib.util.find_spec("distributed") is None:
        raise UsageError("--jobs and --scheduler need Dask distributed: pip install 'cmg-ompl[sweep]'")
    try:
        configs = parse_configs(args.planners)
    except ConfigError as error:
        raise UsageError(f"--planners: {error}") from None
    tasks = [Path(task) for task in args.tasks]
    from .benchmarking import task_specs

    task_specs(tasks)
    if args.jobs or args.scheduler:
        from .sweep import quiet_dask

        quiet_dask()
    print(f"{len(tasks)} task(s) x {len(configs)} configuration(s) x {args.runs} run(s) of {args.time_limit:g} s: "
          f"{', '.join(c.name for c in configs)}")
    try:
        rows = benchmark(tasks, configs, runs=args.runs, time_limit=args.time_limit, memory_limit=args.memory_limit,
                         out=args.out, logs=args.logs, jobs=args.jobs, scheduler=args.scheduler,
                         on_progress=_progress_printer([]))
    except ResultsError as error:
        raise UsageError(f"--out {error}") from None
    print(_benchmark_summary(rows))
    print(f"wrote {args.out}" + (f" and the logs in {args.logs}" if args.logs else ""))
    return 0


def _benchmark_summary(rows: list[dict]) -> str:
    """Per task and configuration: runs solved, solved runs verified, median time."""
    import statistics

    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["task"], row["planner"]), []).append(row)
    lines = []
    for (task, planner), runs in groups.items():
        solved = [r for r in runs if r.get("solved")]
        median = statistics.median(float(r.get("time", 0.0)) for r in runs)
        lines.append(f"{task} | {planner}: solved {len(solved)}/{len(runs)}, verified "
                     f"{sum(bool(r.get('verified')) for r in solved)}/{len(solved)}, median time {median:.3g} s")
    return "\n".join(lines)


def _benchmark_plot(args) -> int:
    import sqlite3

    from .benchmark_plot import draw_benchmark

    if args.tasks or args.out:
        raise UsageError("benchmark --plot takes no task files nor --out; it draws RESULTS.db into -o OUT.png")
    if not args.picture:
        raise UsageError("benchmark --plot: the following argument is required: -o")
    _output_ok(args.picture, "-o", PICTURE_SUFFIXES)
    if not Path(args.plot).is_file():
        raise UsageError(f"--plot {args.plot}: no such file")
    try:
        count = draw_benchmark(args.plot, args.picture)
    except (sqlite3.DatabaseError, ValueError) as error:
        raise UsageError(f"--plot {args.plot}: {error}") from None
    print(f"wrote {args.picture} ({count} experiment(s))")
    return 0


HTML_SUFFIXES = (".html", ".htm")


def _add_view(commands) -> None:
    _plan_file_command(commands, "view", "OUT.html", help="write a plan file's interactive viewer page (HTML)",
                       description="Write one self-contained HTML page that replays the plan step by step: the "
                       "object, fingers and contacts with their modes and forces, the verifier's verdict with the "
                       "failing steps. It needs no network; #step=N in its URL opens step N. Exit 0 written (whatever "
                       "the verdict), 2 bad input.")


def _view(args) -> int:
    from .loader import load_problem
    from .verifier import verify
    from .viewer import write_html

    _output_ok(args.out, "--out", HTML_SUFFIXES)
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    report = verify(problem, trajectory)
    write_html(problem, trajectory, args.out, report)
    print(f"verifier: {report.verdict}; wrote {args.out}")
    return 0


_COMMANDS = {"show": _show, "plan": _plan, "sweep": _sweep, "verify": _verify, "plot": _plot, "animate": _animate,
             "simplify": _simplify, "benchmark": _benchmark, "view": _view}


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """warnings.showwarning for the command line: a ProblemWarning as one line on stderr, others as usual."""
    if issubclass(category, ProblemWarning):
        print(f"warning: {message}", file=sys.stderr)
    else:
        _PYTHON_SHOWWARNING(message, category, filename, lineno, file, line)


_PYTHON_SHOWWARNING = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    stdout = sys.stdout
    sys.stdout = _PipeSafe(stdout)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            args = parser.parse_args(argv)
            return _COMMANDS[args.command](args)
    except (UsageError, ProblemError, TrajectoryError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted by SIGINT", file=sys.stderr)
        return 128 + signal.SIGINT
    except Interrupted as stop:
        print(f"interrupted by {stop}", file=sys.stderr)
        return 128 + stop.signum
    finally:
        sys.stdout.flush()
        sys.stdout = stdout


if __name__ == "__main__":
    sys.exit(main())
