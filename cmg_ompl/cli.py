"""The `cmg-ompl` command: show a task, plan it, verify, draw, animate, simplify or view a plan; `sweep` and
`benchmark` are in cli_sweep and cli_benchmark, what the subcommands share in cli_common.

Exit status: 0 success (a plan found / a plan valid), 1 not solved or invalid, 2 bad input (one line on stderr),
130 or 143 interrupted by SIGINT or SIGTERM. Output files are written before anything is printed, and a closed stdout
(`| head -1`) changes no file and no exit status.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings
from typing import TextIO

from .atomic import write_atomic
from .cli_benchmark import add_benchmark, benchmark_command
from .cli_common import (HTML_SUFFIXES, PICTURE_SUFFIXES, Interrupted, UsageError, check_matches, load_trajectory,
                         output_ok, plan_file_command, signals_stop, simplified_text)
from .cli_sweep import add_sweep, sweep_command
from .errors import ProblemError, ProblemWarning
from .settings import Interval, add_arguments, given
from .trajectory import TrajectoryError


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
    add_sweep(commands)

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
    add_benchmark(commands)
    _add_view(commands)
    return parser


def _show(args) -> int:
    from .plot import draw_problem
    from .loader import load_problem

    output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    draw_problem(problem, args.plot)
    print(f"wrote {args.plot}")
    return 0


def _plan(args) -> int:
    from .api import plan
    from .loader import load_problem
    from .progress import ProgressLine
    from .verifier import verify

    output_ok(args.out, "--out")
    output_ok(args.plot, "--plot", PICTURE_SUFFIXES)
    output_ok(args.gif, "--gif", (".gif",))
    output_ok(args.tree, "--tree", PICTURE_SUFFIXES)
    output_ok(args.html, "--html", HTML_SUFFIXES)
    problem = load_problem(args.problem)
    line = None if args.quiet or not sys.stderr.isatty() else ProgressLine(sys.stderr)
    with signals_stop(first_stops=True) as caught:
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
        print(simplified_text(trajectory))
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
    trajectory = load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    report = verify(problem, trajectory)
    print(report.summary())
    return 0 if report.complete else 1


def _plot(args) -> int:
    from .plot import draw_plan
    from .loader import load_problem

    output_ok(args.out, "--out", PICTURE_SUFFIXES)
    problem = load_problem(args.problem)
    trajectory = load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    draw_plan(problem, trajectory, args.out, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _animate(args) -> int:
    from .plot import animate
    from .loader import load_problem

    output_ok(args.out, "--out", (".gif",))
    problem = load_problem(args.problem)
    trajectory = load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    animate(problem, trajectory, args.out, fps=args.fps, size=args.size, dpi=args.dpi)
    print(f"wrote {args.out}")
    return 0


def _add_simplify(commands) -> None:
    simplify = plan_file_command(commands, "simplify", "OUT.json",
                                  help="shorten a plan file by contact-aware shortcuts",
                                  description="Shortcut a plan under the planner's physics (cmg_ompl.simplify) and "
                                  "write it; the result passes the verifier, else it is the input. Exit 0 valid and "
                                  "reaching the goal, 1 otherwise, 2 bad input.")
    simplify.add_argument("--seed", type=Interval(0, integer=True).parse, help="default: the plan's seed")


def _simplify(args) -> int:
    from .loader import load_problem
    from .simplification import simplify
    from .verifier import verify

    output_ok(args.out, "--out")
    problem = load_problem(args.problem)
    trajectory = load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    result = simplify(problem, trajectory, seed=trajectory.seed if args.seed is None else args.seed)
    write_atomic(args.out, result.to_json())
    report = verify(problem, result)
    print(f"{problem.name}: {simplified_text(result)}")
    print(f"verifier: {report.verdict} ({report.steps_checked} steps checked)")
    print(f"wrote {args.out}")
    return 0 if report.complete else 1


def _add_view(commands) -> None:
    plan_file_command(commands, "view", "OUT.html", help="write a plan file's interactive viewer page (HTML)",
                       description="Write one self-contained HTML page that replays the plan step by step: the "
                       "object, fingers and contacts with their modes and forces, the verifier's verdict with the "
                       "failing steps. It needs no network; #step=N in its URL opens step N. Exit 0 written (whatever "
                       "the verdict), 2 bad input.")


def _view(args) -> int:
    from .loader import load_problem
    from .verifier import verify
    from .viewer import write_html

    output_ok(args.out, "--out", HTML_SUFFIXES)
    problem = load_problem(args.problem)
    trajectory = load_trajectory(args.trajectory)
    check_matches(problem, trajectory, args.trajectory)
    report = verify(problem, trajectory)
    write_html(problem, trajectory, args.out, report)
    print(f"verifier: {report.verdict}; wrote {args.out}")
    return 0


_COMMANDS = {"show": _show, "plan": _plan, "sweep": sweep_command, "verify": _verify, "plot": _plot,
             "animate": _animate, "simplify": _simplify, "benchmark": benchmark_command, "view": _view}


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
