"""Reproduce the paper's Table I: every problem with every seed, each plan checked by cmg_ompl.verify.

Each run is cmg_ompl.api.plan(problem, seed=s, time_limit=S) with the task file's node cap, in a pool of spawned
worker processes; then verify(problem, trajectory). A run succeeds when it is solved AND its plan verifies; a solved
plan that fails verification is a failure and is listed with its first failure reason. Time is the planner's own
planning time (Trajectory.planning_time_s). A Markdown table puts our numbers next to the paper's, followed by the
machine, the command line and the failed runs; --out writes every run's record as JSON.

Run from the repository root:
  python -m benchmarks.table1 [--problems p1,p2,...] [--seeds 0-9] [--time-limit S] [--jobs N] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
PAPER = {  # Table I: successes of 10, time min/median/max (s), medians of nodes in tree, nodes in path, modes in path
    "p1": (10, (0.11, 0.26, 0.61), 7, 4, 3),
    "p2": (10, (0.64, 1.97, 12.84), 14.5, 5, 3),
    "p3": (10, (0.45, 1.46, 3.62), 16.5, 8, 5),
    "p4": (9, (3.18, 4.25, 8.74), 44, 11, 5),
    "p5": (8, (2.05, 7.56, 15.78), 107, 17, 9),
    "p6": (6, (1.98, 16.97, 43.12), 480, 25.5, 4.5),
    "p7": (10, (0.71, 3.62, 5.54), 68.5, 18.5, 9.5),
}


def problem_file(name: str) -> Path:
    """The task file problems/<name>*.toml; the name must match exactly one file by prefix."""
    matches = sorted(PROBLEMS.glob(f"{name}*.toml"))
    if len(matches) != 1:
        raise argparse.ArgumentTypeError(f"problem {name!r} matches {len(matches)} files in {PROBLEMS}")
    return matches[0]


def parse_problems(text: str) -> list[Path]:
    return [problem_file(name.strip()) for name in text.split(",") if name.strip()]


def parse_seeds(text: str) -> list[int]:
    """Seeds from a list of integers and ranges: "0-9", "0,3,5", "0-4,7"."""
    seeds = []
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            seeds.extend(range(int(low), int(high or low) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad seed list {text!r}; expected e.g. 0-9 or 0,3,5") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"empty seed list {text!r}")
    return seeds


def run_one(path: str, seed: int, time_limit: float) -> dict:
    """Plan one problem with one seed and verify the plan: the run's JSON record (executed in a worker)."""
    from ompl import util as ou

    from cmg_ompl.api import plan
    from cmg_ompl.problem import load_problem
    from cmg_ompl.verifier import verify

    ou.setLogLevel(ou.LogLevel.LOG_WARN)  # OMPL's info lines would go to stdout, between the table's lines
    problem = load_problem(path)
    record = {"problem": problem.name, "seed": seed, "solved": False, "verified": False, "planning_time_s": None,
              "tree_nodes": None, "path_nodes": None, "contact_modes_in_path": None, "finger_relocations": None,
              "first_failure": None}
    try:
        trajectory = plan(problem, seed=seed, time_limit=time_limit).trajectory
        report = verify(problem, trajectory)
    except Exception as error:  # a crashed run is a failed run, reported with its error
        record["first_failure"] = f"error: {type(error).__name__}: {error}"
        return record
    stats = trajectory.stats()
    record.update(solved=trajectory.solved, verified=report.valid, planning_time_s=trajectory.planning_time_s,
                  first_failure=str(report.failures[0]) if report.failures else None,
                  **{key: stats[key] for key in ("tree_nodes", "path_nodes", "contact_modes_in_path",
                                                 "finger_relocations")})
    return record


def succeeded(record: dict) -> bool:
    return record["solved"] and record["verified"]


def failure_text(record: dict) -> str:
    """Why a run failed: the verification's first failure (or the error), else that it was not solved."""
    if record["first_failure"] is not None:
        prefix = "solved but invalid: " if record["solved"] else ""
        return prefix + record["first_failure"]
    return f"not solved in {record['planning_time_s']:.2f} s ({record['tree_nodes']} tree nodes)"


def run_all(tasks: list[tuple[str, int]], time_limit: float, jobs: int) -> list[dict]:
    """Every (task file, seed) in a spawned process pool, with a progress line on stderr."""
    records, failures, started = [], 0, time.perf_counter()
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [pool.submit(run_one, path, seed, time_limit) for path, seed in tasks]
        for future in as_completed(futures):
            records.append(future.result())
            failures += not succeeded(records[-1])
            elapsed = time.perf_counter() - started
            left = elapsed / len(records) * (len(tasks) - len(records))
            print(f"\rruns {len(records)}/{len(tasks)}, failures {failures}, elapsed {elapsed:.0f} s, "
                  f"left ~{left:.0f} s   ", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    return sorted(records, key=lambda r: (r["problem"], r["seed"]))


def median(values) -> str:
    return f"{np.median(values):g}" if values else "-"


def table(records: list[dict], names: list[str]) -> list[str]:
    """The Markdown rows of Table I, ours next to the paper's, one per problem."""
    lines = ["Table I, ours vs the paper. Success: solved and verified runs. Time (planning time, s) and node "
             "counts: over the successful runs only, as in the paper.", "",
             "| Problem | Success | paper | Time min/med/max (s) | paper | Nodes in tree | paper "
             "| Nodes in path | paper | Contact modes in path | paper |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name in names:
        runs = [r for r in records if r["problem"] == name]
        good = [r for r in runs if succeeded(r)]
        times = [r["planning_time_s"] for r in good]
        ours_time = f"{min(times):.2f}/{np.median(times):.2f}/{max(times):.2f}" if times else "-"
        paper = PAPER.get(name[:2])
        p_success, p_time, p_tree, p_path, p_modes = (
            (f"{paper[0]}/10", "/".join(f"{t:g}" for t in paper[1]), *(f"{x:g}" for x in paper[2:]))
            if paper else ("-",) * 5)
        lines.append(f"| {name} | {len(good)}/{len(runs)} | {p_success} | {ours_time} | {p_time} "
                     f"| {median([r['tree_nodes'] for r in good])} | {p_tree} "
                     f"| {median([r['path_nodes'] for r in good])} | {p_path} "
                     f"| {median([r['contact_modes_in_path'] for r in good])} | {p_modes} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=parse_problems, default=sorted(PROBLEMS.glob("p*.toml")),
                        help="comma-separated problem names or prefixes, e.g. p1,p2 (default: all)")
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 or 0,3,5 (default 0-9)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per run (default 60)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="worker processes (default: CPU count)")
    parser.add_argument("--out", type=Path, help="write the run records to this JSON file")
    args = parser.parse_args()
    if not args.time_limit > 0 or args.jobs < 1:
        parser.error("--time-limit must be > 0 and --jobs >= 1")
    tasks = [(str(path), seed) for path in args.problems for seed in args.seeds]
    records = run_all(tasks, args.time_limit, args.jobs)
    command = shlex.join(["python", "-m", "benchmarks.table1", *sys.argv[1:]])
    names = sorted({r["problem"] for r in records})
    print("\n".join(table(records, names)))
    print(f"\nmachine: {machine()}; {args.jobs} worker processes\ncommand: {command}")
    failed = [r for r in records if not succeeded(r)]
    if failed:
        print("\nfailed runs:")
        for r in failed:
            print(f"- {r['problem']} seed {r['seed']}: {failure_text(r)}")
    if args.out:
        args.out.write_text(json.dumps({"command": command, "machine": machine(), "time_limit_s": args.time_limit,
                                        "runs": records}, indent=1) + "\n")


if __name__ == "__main__":
    main()
