"""Planner configurations side by side: the stability-margin filter (P4, P5) and Algorithm 1 vs Algorithm 2 (P1-P3).

Each run is cmg_ompl.api.plan(problem, seed=s, time_limit=S, **configuration) on Dask (cmg_ompl.sweep, a local
cluster of --jobs processes), then verify(problem, trajectory); a run succeeds when it is solved and its plan verifies. Every
stability run computes the margins of its path (stability_margin_min = 0 filters nothing), so the table compares the
smallest margin along the path (in units of the object's weight) with and without the filter. Times are the planner's
own planning time over all runs, failures included. Prints Markdown tables, the machine and the command line.

Run from the repository root:
  python -m benchmarks.bench_configurations [--part stability|algorithms|both] [--seeds 0-4] [--margin 0.05]
                                            [--time-limit S] [--jobs N]
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402
from benchmarks.table1 import problem_file  # noqa: E402
from cmg_ompl.sweep import make_runs, parse_seeds, stream  # noqa: E402

STABILITY_PROBLEMS = ("p4", "p5")
ALGORITHM_PROBLEMS = ("p1", "p2", "p3")


def stability_configurations(margin: float) -> dict[str, dict]:
    """No filter (margins only reported), the filter, and the filter with relocations ranked by margin."""
    return {"no filter": {"stability_margin_min": 0.0},
            f"filter {margin:g}": {"stability_margin_min": margin},
            f"filter {margin:g}, 3 relocation candidates": {"stability_margin_min": margin,
                                                              "relocation_candidates": 3}}


ALGORITHM_CONFIGURATIONS = {"Algorithm 1 (rrt)": {"planner": "rrt"},
                            "Algorithm 2 (random-tree)": {"planner": "random-tree"}}


def run_all(tasks: list[tuple[Path, int, float, str, dict]], jobs: int | None) -> list[dict]:
    """Every (task file, seed, time limit, configuration, parameters) planned and verified on Dask (cmg_ompl.sweep), in
    task order: each run's record."""
    runs, configuration_of = [], {}
    for path, seed, time_limit, configuration, params in tasks:
        (run,) = make_runs([path], [seed], time_limit, params)
        runs.append(run)
        configuration_of[run.run_key] = configuration
    rows = {row["run_key"]: row for row in stream(runs, jobs=jobs)}
    records = []
    for run in runs:
        row = rows[run.run_key]
        records.append({"problem": row["task"], "configuration": configuration_of[run.run_key], "seed": row["seed"],
                        "success": row["solved"] is True and row["valid"] is True,
                        "time_s": row["planning_time_s"], "tree_nodes": row["tree_nodes"],
                        "min_margin": row.get("min_stability_margin")})
    return records


def spread(values: list[float], digits: int) -> str:
    """'median (min-max)' of the values, '-' for none."""
    if not values:
        return "-"
    return f"{np.median(values):.{digits}f} ({min(values):.{digits}f}-{max(values):.{digits}f})"


def table(records: list[dict], with_margin: bool) -> list[str]:
    """Markdown rows, one per problem and configuration, in the records' order."""
    header = "| Problem | Configuration | Success | Time (s) median (min-max) | Tree nodes median (min-max) |"
    rule = "|---|---|---:|---:|---:|"
    if with_margin:
        header += " Min margin along the path, successful runs: median (min-max) |"
        rule += "---:|"
    lines = [header, rule]
    for key in dict.fromkeys((r["problem"], r["configuration"]) for r in records):
        runs = [r for r in records if (r["problem"], r["configuration"]) == key]
        good = [r for r in runs if r["success"]]
        row = (f"| {key[0]} | {key[1]} | {len(good)}/{len(runs)} | {spread([r['time_s'] for r in runs], 2)} "
               f"| {spread([r['tree_nodes'] for r in runs], 0)} |")
        if with_margin:
            row += f" {spread([r['min_margin'] for r in good], 3)} |"
        lines.append(row)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("stability", "algorithms", "both"), default="both")
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(5)), help="e.g. 0-4 (default 0-4)")
    parser.add_argument("--margin", type=float, default=0.05,
                        help="the filter's stability_margin_min, in object weights (default 0.05)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per run (default 60)")
    parser.add_argument("--jobs", type=int, help="worker processes (default: CPU count)")
    args = parser.parse_args()
    if not args.time_limit > 0 or (args.jobs is not None and args.jobs < 1) or not args.margin >= 0:
        parser.error("--time-limit must be > 0, --jobs >= 1 and --margin >= 0")
    parts = []
    if args.part in ("stability", "both"):
        parts.append(("Stability-margin filter", STABILITY_PROBLEMS, stability_configurations(args.margin), True))
    if args.part in ("algorithms", "both"):
        parts.append(("Algorithm 1 vs Algorithm 2", ALGORITHM_PROBLEMS, ALGORITHM_CONFIGURATIONS, False))
    for title, problems, configurations, with_margin in parts:
        tasks = [(problem_file(name), seed, args.time_limit, configuration, params)
                 for name in problems for configuration, params in configurations.items() for seed in args.seeds]
        print(f"\n{title}, seeds {','.join(map(str, args.seeds))}, time limit {args.time_limit:g} s\n")
        print("\n".join(table(run_all(tasks, args.jobs), with_margin)), flush=True)
    command = shlex.join(["python", "-m", "benchmarks.bench_configurations", *sys.argv[1:]])
    print(f"\nmachine: {machine()}\ncommand: {command}")


if __name__ == "__main__":
    main()
