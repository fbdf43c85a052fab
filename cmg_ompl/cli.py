"""The `cmg-ompl` command: show a task, plan it, verify, draw or animate a plan.

Exit status: 0 success (a plan found / a plan valid), 1 not solved or invalid, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .api import MAX_TIME_LIMIT, PLANNERS
from .atomic import write_atomic
from .errors import ProblemError
from .problem import Problem
from .settings import Interval, add_arguments, given
from .sweep import parse_seeds
from .trajectory import Trajectory, TrajectoryError

if TYPE_CHECKING:
    from .progress import Progress


class UsageError(Exception):
    """A bad command-line argument."""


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


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < value <= MAX_TIME_LIMIT:
        raise argparse.ArgumentTypeError(f"must be > 0 and <= {MAX_TIME_LIMIT:g} seconds, got {text}")
    return value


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
                               "Exit 0 solved, 1 not solved within the limits, 2 bad input.")
    plan.add_argument("problem", metavar="PROBLEM.toml", help="the task file")
    plan.add_argument("--time-limit", type=_seconds, metavar="SECONDS",
                      help="time limit of the search and the simplification of its path (default: the task "
                           "file's, else 60)")
    plan.add_argument("--planner", choices=tuple(PLANNERS), default="rrt",
                      help="rrt: Algorithm 1 (default); random-tree: Algorithm 2, every node extended per sample")
    add_arguments(plan.add_argument_group("planner parameters"))
    plan.add_argument("--out", metavar="PLAN.json", help="write the trajectory here (also when unsolved)")
    plan.add_argument("--plot", metavar="PLAN.png", help="draw the plan here")
    plan.add_argument("--gif", metavar="PLAN.gif", help="animate the plan here")
    plan.add_argument("--tree", metavar="TREE.png", help="draw the explored tree here")
    plan.add_argument("--quiet", action="store_true",
                      help="no live progress line on stderr (shown on a terminal once a run lasts 1 s)")

    sweep = commands.add_parser("sweep", help="plan many tasks and seeds on Dask, every plan verified",
                                description="Plan every task with every seed on a Dask cluster (a local one of "
                                "--jobs processes, or --scheduler's), verify each plan, and write DIR/<task>-s<seed>"
                                ".json and DIR/summary.csv. A rerun into the same DIR skips the runs already done "
                                "with the same task and parameters. Exit 0 when every run finished (solved or not), "
                                "1 when a run crashed, 2 bad input (nothing is run).")
    sweep.add_argument("tasks", nargs="+", metavar="TASK.toml", help="the task files")
    sweep.add_argument("--seeds", type=parse_seeds, required=True, metavar="A-B", help="e.g. 0-99 or 0,3,5")
    sweep.add_argument("--time-limit", type=_seconds, metavar="SECONDS",
                       help="per run (default: each task file's, else 60)")
    add_arguments(sweep.add_argument_group("planner parameters"), exclude=("seed",))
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
    from .problem import load_problem

    _output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    draw_problem(problem, args.plot)
    print(f"wrote {args.plot}")
    return 0


def _plan(args) -> int:
    from .api import plan
    from .problem import load_problem
    from .verifier import verify

    _output_ok(args.out, "--out")
    _output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    _output_ok(args.gif, "--gif", (".gif",))
    _output_ok(args.tree, "--tree", PICTURE_SUFFIXES)
    from .progress import ProgressLine

    problem = load_problem(args.problem)
    time_limit = args.time_limit or problem.time_limit or 60.0
    line = None if args.quiet or not sys.stderr.isatty() else ProgressLine(sys.stderr)
    try:
        result = plan(problem, time_limit=time_limit, planner=args.planner, progress=line, **given(args))
    finally:
        if line is not None:
            line.clear()
    trajectory = result.trajectory
    stats = trajectory.stats()
    margin = trajectory.min_stability_margin
    margin_text = "" if margin is None else f" | min stability margin {margin:.3f}"
    print(f"{problem.name}: {'solved' if trajectory.solved else 'NOT solved'} in {trajectory.planning_time_s:.2f} s"
          f" | trees {stats['trees']} | tree nodes {stats['tree_nodes']} | path nodes {stats['path_nodes']}"
          f" | contact modes {stats['contact_modes_in_path']} | relocations {stats['finger_relocations']}"
          f"{margin_text} | status {result.status}")
    if trajectory.unsimplified is not None:
        print(_simplified_text(trajectory))
    if result.stopped_by is not None:
        print(_stop_text(result, time_limit))
    started = time.perf_counter()
    report = verify(problem, trajectory)
    print(f"verifier: {report.verdict} ({report.steps_checked} steps checked in "
          f"{time.perf_counter() - started:.2f} s)")
    if not report.valid:
        print(report.summary())
    if args.out:
        write_atomic(args.out, trajectory.to_json())
        print(f"wrote {args.out}")
    _draw(problem, trajectory, args, result)
    return 0 if trajectory.solved and report.valid else 1


def _simplified_text(trajectory) -> str:
    """The simplification's counts, raw -> simplified, and its time."""
    raw = trajectory.unsimplified
    return (f"simplified in {trajectory.simplification_time_s:.2f} s: contact modes {raw['contact_modes_in_path']} -> "
            f"{trajectory.contact_modes_in_path} | distinct contact states {raw['distinct_contact_states']} -> "
            f"{trajectory.distinct_contact_states} | relocations {raw['finger_relocations']} -> "
            f"{trajectory.finger_relocations} | steps {raw['steps']} -> {len(trajectory.steps)}")


def _stop_text(result, time_limit: float) -> str:
    """Which limit stopped an unsolved run, and whether a larger one can help: not when nothing ever moved the
    object from the start (the tree is the start alone), which more time or nodes would only repeat."""
    limit = (f"the node cap (--max-nodes {result.settings['max_nodes']})" if result.stopped_by == "max_nodes"
             else f"the time limit (--time-limit {time_limit:g})")
    if len(result.poses) == 1:
        return (f"stopped at {limit}: no extension moved the object from the start; check the fingers' count, "
                f"friction and force limit against the weight")
    return f"stopped at {limit}; a larger one searches further"


def _draw(problem, trajectory, args, result) -> None:
    if not (args.plot or args.gif or args.tree):
        return
    from . import plot  # matplotlib: most of a second to import

    if args.plot:
        plot.draw_plan(problem, trajectory, args.plot)
        print(f"wrote {args.plot}")
    if args.gif:
        plot.animate(problem, trajectory, args.gif)
        print(f"wrote {args.gif}")
    if args.tree:
        plot.draw_tree(problem, result.poses, result.parents, result.path_indices, args.tree,
                       waypoints=len(result.poses) - trajectory.stats()["tree_nodes"])
        print(f"wrote {args.tree}")


def _verify(args) -> int:
    from .problem import load_problem
    from .verifier import verify

    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    report = verify(problem, trajectory)
    print(report.summary())
    return 0 if report.complete else 1


def _sweep(args) -> int:
    from .sweep import make_runs, quiet_dask, sweep

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out}: is a file, expected a folder")
    if importlib.util.find_spec("distributed") is None:
        raise UsageError("sweep needs Dask distributed: pip install 'cmg-ompl[sweep]'")

    quiet_dask()
    runs = make_runs([Path(task) for task in args.tasks], args.seeds, args.time_limit, given(args))
    where = f"the scheduler at {args.scheduler}" if args.scheduler else \
        f"a local cluster of {args.jobs or os.cpu_count()} processes"
    print(f"{len(runs)} runs ({len(args.tasks)} task(s) x {len(args.seeds)} seed(s)) on {where}")
    rows = sweep(runs, out, jobs=args.jobs, scheduler=args.scheduler, on_progress=_progress_printer())
    good = sum(1 for r in rows if str(r["solved"]) == "True" and str(r["valid"]) == "True")
    crashed = [r for r in rows if r["error"]]
    print(f"{good} of {len(rows)} runs solved and verified, {len(crashed)} crashed; wrote {out / 'summary.csv'}")
    for row in crashed:
        print(f"crashed: {row['task']} seed {row['seed']}: {row['error']}", file=sys.stderr)
    return 1 if crashed else 0


def _progress_printer():
    """A Progress callback: a line redrawn in place on a terminal, else a line every 5 % of the runs."""
    tty = sys.stderr.isatty()
    shown = []

    def show(progress: Progress) -> None:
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
    from .problem import load_problem

    _output_ok(args.out, "--out", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    draw_plan(problem, trajectory, args.out, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _animate(args) -> int:
    from .plot import animate
    from .problem import load_problem

    _output_ok(args.out, "--out", (".gif",))
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    animate(problem, trajectory, args.out, fps=args.fps, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _add_simplify(commands) -> None:
    simplify = commands.add_parser("simplify", help="shorten a plan file by contact-aware shortcuts",
                                   description="Shortcut a plan under the planner's physics (cmg_ompl.simplify) and "
                                   "write it; the result passes the verifier, else it is the input. Exit 0 valid and "
                                   "reaching the goal, 1 otherwise, 2 bad input.")
    simplify.add_argument("problem", metavar="PROBLEM.toml")
    simplify.add_argument("trajectory", metavar="PLAN.json")
    simplify.add_argument("-o", "--out", metavar="OUT.json", required=True)
    simplify.add_argument("--seed", type=Interval(0, integer=True).parse, help="default: the plan's seed")


def _simplify(args) -> int:
    from .problem import load_problem
    from .simplification import simplify
    from .verifier import verify

    _output_ok(args.out, "--out")
    problem = load_problem(args.problem)
    trajectory = _load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    result = simplify(problem, trajectory, seed=trajectory.seed if args.seed is None else args.seed)
    print(f"{problem.name}: {_simplified_text(result)}")
    report = verify(problem, result)
    print(f"verifier: {report.verdict} ({report.steps_checked} steps checked)")
    write_atomic(args.out, result.to_json())
    print(f"wrote {args.out}")
    return 0 if report.complete else 1


_COMMANDS = {"show": _show, "plan": _plan, "sweep": _sweep, "verify": _verify, "plot": _plot, "animate": _animate,
             "simplify": _simplify}


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return _COMMANDS[args.command](args)
    except (UsageError, ProblemError, TrajectoryError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
