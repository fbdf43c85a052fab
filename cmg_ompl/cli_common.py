"""What the `cmg-ompl` subcommands share: their errors, the signals that stop them, output-path checks, reading a
plan file, the progress line of many runs, and the simplification's one-line summary."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

from .problem import Problem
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
def signals_stop(first_stops: bool) -> Iterator[list[int]]:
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


PICTURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def output_ok(path: str | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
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


def load_trajectory(path: str) -> Trajectory:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise TrajectoryError(f"{path}: (file): cannot read: {error}") from None
    return Trajectory.from_json(text, source=path)


HTML_SUFFIXES = (".html", ".htm")


def simplified_text(trajectory) -> str:
    """The simplification's counts, raw -> simplified, and its time."""
    raw = trajectory.unsimplified
    return (f"simplified in {trajectory.simplification_time_s:.2f} s: contact modes {raw['contact_modes_in_path']} -> "
            f"{trajectory.contact_modes_in_path} | distinct contact states {raw['distinct_contact_states']} -> "
            f"{trajectory.distinct_contact_states} | relocations {raw['finger_relocations']} -> "
            f"{trajectory.finger_relocations} | steps {raw['steps']} -> {len(trajectory.steps)}")


PROGRESS_LINES = 20
"""Lines the progress of many runs prints when stderr is no terminal: one every 5 % of the runs."""


def progress_printer(finished: list[int]):
    """A SweepProgress callback: a line redrawn in place on a terminal, else a line every 5 % of the runs; nothing
    when there is nothing to run. `finished` gets the count of runs done after each call."""
    tty = sys.stderr.isatty()
    shown = []

    def show(progress: SweepProgress) -> None:
        finished.append(progress.done)
        if progress.total == 0:
            return
        step = max(1, progress.total // PROGRESS_LINES)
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


def plan_file_command(commands, name: str, out: str, **texts) -> argparse.ArgumentParser:
    """A subcommand that reads PROBLEM.toml and PLAN.json and writes -o/--out `out`."""
    command = commands.add_parser(name, **texts)
    command.add_argument("problem", metavar="PROBLEM.toml")
    command.add_argument("trajectory", metavar="PLAN.json")
    command.add_argument("-o", "--out", metavar=out, required=True)
    return command
