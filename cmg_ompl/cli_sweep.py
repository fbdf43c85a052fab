"""`cmg-ompl sweep`: many tasks and seeds planned on Dask, every plan verified (cmg_ompl.sweep)."""

from __future__ import annotations

import importlib.util
import os
import signal
import sys
from pathlib import Path

from .cli_common import Interrupted, UsageError, progress_printer, signals_stop
from .settings import Interval, add_arguments, given
from .sweep import parse_seeds


def add_sweep(commands) -> None:
    """The sweep subcommand's parser."""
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


def sweep_command(args) -> int:
    """Plan and verify every task with every seed not yet done in --out; the exit status of the module docstring of
    cli."""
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
        with signals_stop(first_stops=False):
            rows = sweep(runs, out, jobs=args.jobs, scheduler=args.scheduler,
                         on_progress=progress_printer(finished))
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
