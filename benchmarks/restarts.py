"""Restart strategies side by side: one tree grown until the time limit, fresh trees at a fixed node cap, fresh
trees on Luby's schedule of node caps alone, and on Luby's schedule of node caps and stall limits (the default).

Every task runs every seed under each strategy on Dask (cmg_ompl.sweep); a run succeeds when it is solved within
the time limit and its plan verifies. Prints a Markdown table per task: success, median and 90th-percentile
planning time (failures count as the time limit), median trees, then the machine and the command.

  python benchmarks/restarts.py [TASK.toml ...] [--seeds 0-29] [--time-limit 20] [--strategies 0,3]
                                [--jobs N | --scheduler ADDRESS]
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.sweep import Progress, Run, make_runs, parse_seeds, stream  # noqa: E402

GROWTH_CAP = 10 ** 9
"""The node cap of the single growing tree: never reached, so the time limit ends the run."""

STRATEGIES = {
    "one tree, grown until the time limit": {"restarts": False, "max_nodes": GROWTH_CAP},
    "restarts, fixed cap max_nodes": {"restarts": True, "restart_schedule": "fixed", "stall_attempts": None},
    "restarts at Luby node caps only": {"restarts": True, "restart_schedule": "luby", "stall_attempts": None},
    "restarts at Luby node caps or stalls (default)": {"restarts": True, "restart_schedule": "luby"},
}
"""Planner parameters of each strategy (the rest are the defaults)."""

DEFAULT_TASKS = [ROOT / "problems" / "p7_planar_passage.toml", ROOT / "examples" / "box_corner.toml",
                 ROOT / "examples" / "star_roll.toml", ROOT / "examples" / "puck_maze.toml"]


def runs_of(paths: list[Path], seeds: list[int], time_limit: float, strategies: list[str]
            ) -> tuple[list[Run], dict[str, str]]:
    """One run per task, seed and strategy, and the strategy of each run by its run key."""
    runs, strategy_of = [], {}
    for strategy in strategies:
        mine = make_runs(paths, seeds, time_limit, STRATEGIES[strategy])
        runs += mine
        strategy_of.update({run.run_key: strategy for run in mine})
    return runs, strategy_of


def table(rows: list[tuple[str, dict]], name: str, time_limit: float, strategies: list[str]) -> list[str]:
    lines = [f"{name}, time limit {time_limit:g} s:", "",
             "| strategy | success | median time (s) | p90 time (s) | median trees |", "|---|---:|---:|---:|---:|"]
    for strategy in strategies:
        mine = [row for source, row in rows if source == strategy and row["task"] == name]
        good = [r["solved"] is True and r["valid"] is True for r in mine]
        times = [r["planning_time_s"] if ok else time_limit for r, ok in zip(mine, good)]
        trees = [r["trees"] for r in mine if r["trees"] != ""]
        lines.append(f"| {strategy} | {sum(good)}/{len(mine)} | {np.median(times):.2f} | "
                     f"{np.percentile(times, 90):.2f} | {np.median(trees):g} |")
    return lines + [""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=DEFAULT_TASKS)
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(30)), help="default 0-29")
    parser.add_argument("--time-limit", type=float, default=20.0, help="seconds per run (default 20)")
    parser.add_argument("--strategies", default=",".join(map(str, range(len(STRATEGIES)))),
                        help=f"comma-separated indices into: {'; '.join(STRATEGIES)} (default: all)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, help="worker processes of a local cluster (default: CPU count)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler")
    args = parser.parse_args()
    try:
        strategies = [list(STRATEGIES)[int(i)] for i in args.strategies.split(",")]
    except (ValueError, IndexError):
        parser.error(f"--strategies: bad list {args.strategies!r}; indices 0-{len(STRATEGIES) - 1}")
    runs, strategy_of = runs_of(args.tasks, args.seeds, args.time_limit, strategies)
    progress, rows = Progress(total=len(runs)), []
    for row in stream(runs, jobs=args.jobs, scheduler=args.scheduler):
        row.pop("trajectory", None)
        rows.append((strategy_of[row["run_key"]], row))
        progress.count(row)
        print(f"\r{progress.line()}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    for name in dict.fromkeys(run.name for run in runs):
        print("\n".join(table(rows, name, args.time_limit, strategies)))
    print(f"machine: {machine()}\ncommand: {shlex.join(['python', 'benchmarks/restarts.py', *sys.argv[1:]])}")


if __name__ == "__main__":
    main()
