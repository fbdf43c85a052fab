"""Reproduce the paper's Table I: every problem with every seed, each plan checked by cmg_ompl.verify.

Each run is cmg_ompl.api.plan(problem, seed=s, time_limit=S) with the task file's node cap, on Dask
(cmg_ompl.sweep: a LocalCluster of --jobs processes, or --scheduler). The paper's criterion is the default: one
tree per run (restarts off), so a run ends at the node cap; --restarts plans with the product's defaults instead. A
run succeeds when it is solved AND its plan verifies; a solved plan that fails verification is a failure and is
listed with its first failure reason. Time is the planner's own planning time (without the simplification,
which is on by default); nodes in path count the raw path's tree nodes, as the paper's; runs and distinct contact
states are given for the raw paths and the simplified plans, and next to the paper's "contact modes in path" the
motion states (stats.motion_states: the steps that move the object, rests left out; for P6 the finger placements
of those steps, stats.finger_states, the paper's count there). --rate-seeds adds a column: the
success rate over more seeds with its 95 % Wilson interval. A Markdown table puts our numbers next to the paper's,
followed by the machine, the command line and the failed runs; --out writes every run's record as JSON.

Run from the repository root:
  python benchmarks/table1.py [--problems p1,p2,...] [--seeds 0-9] [--rate-seeds 0-99] [--time-limit S]
                              [--restarts] [--jobs N | --scheduler ADDRESS] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.sweep import Progress, Run, make_runs, parse_seeds, stream  # noqa: E402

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


def succeeded(record: dict) -> bool:
    return record["solved"] is True and record["valid"] is True


def failure_text(record: dict) -> str:
    """Why a run failed: the error, the verification's first failure, else that it was not solved."""
    if record["error"]:
        return f"error: {record['error']}"
    if record["first_failure"]:
        prefix = "solved but invalid: " if record["solved"] else "invalid: "
        return prefix + record["first_failure"]
    return (f"not solved in {record['planning_time_s']:.2f} s ({record['trees']} tree(s), "
            f"{record['tree_nodes']} nodes in the last)")


def run_all(runs: list[Run], jobs: int | None, scheduler: str | None) -> list[dict]:
    """Every run on Dask, with a progress line on stderr; the records sorted by problem and seed."""
    records, progress = [], Progress(total=len(runs))
    for row in stream(runs, jobs=jobs, scheduler=scheduler):
        row.pop("trajectory", None)
        records.append(row)
        progress.count(row)
        print(f"\r{progress.line()}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    return sorted(records, key=lambda r: (r["task"], r["seed"]))


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for z = 1.96)."""
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def median(values) -> str:
    return f"{np.median(values):g}" if values else "-"


def raw_and_simplified(records: list[dict], key: str) -> str:
    """The medians of a path count over the records, of the raw paths (stats.unsimplified; the path itself when it
    was not simplified) and of the plans: "raw → simplified", or one number when nothing was simplified."""
    raw = median([r.get("unsimplified", r)[key] for r in records])
    simplified = median([r[key] for r in records])
    return simplified if all("unsimplified" not in r for r in records) else f"{raw} → {simplified}"


def table(records: list[dict], names: list[str], seeds: list[int], rate_seeds: list[int]) -> list[str]:
    """The Markdown rows of Table I, ours next to the paper's, one per problem; with rate_seeds, the success rate
    over them and its 95 % Wilson interval."""
    rate_head = f" Success, seeds {rate_seeds[0]}-{rate_seeds[-1]} (95 % CI) |" if rate_seeds else ""
    lines = ["Success: solved and verified runs. Time (planning time, s) and node counts: over the successful runs "
             "only, as in the paper.", "",
             f"| Problem | Success | paper | Time min/med/max (s) | paper | Nodes in tree | paper "
             f"| Nodes in path (raw) | paper | Runs in path, raw → simplified | Distinct contact states, raw → simplified "
             f"| Motion states, raw → simplified | Contact modes in path, paper |{rate_head}",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if rate_seeds else "")]
    for name in names:
        runs = [r for r in records if r["task"] == name and r["seed"] in seeds]
        good = [r for r in runs if succeeded(r)]
        times = [r["planning_time_s"] for r in good]
        ours_time = f"{min(times):.2f}/{np.median(times):.2f}/{max(times):.2f}" if times else "-"
        paper = PAPER.get(name[:2])
        p_success, p_time, p_tree, p_path, p_modes = (
            (f"{paper[0]}/10", "/".join(f"{t:g}" for t in paper[1]), *(f"{x:g}" for x in paper[2:]))
            if paper else ("-",) * 5)
        rate = ""
        if rate_seeds:
            pool = [r for r in records if r["task"] == name and r["seed"] in rate_seeds]
            wins = sum(succeeded(r) for r in pool)
            low, high = wilson(wins, len(pool))
            rate = f" {wins}/{len(pool)} = {100 * wins / len(pool):.0f} % ({100 * low:.0f}-{100 * high:.0f} %) |"
        lines.append(f"| {name} | {len(good)}/{len(runs)} | {p_success} | {ours_time} | {p_time} "
                     f"| {median([r['tree_nodes'] for r in good])} | {p_tree} "
                     f"| {median([r.get('unsimplified', r)['path_nodes'] for r in good])} | {p_path} "
                     f"| {raw_and_simplified(good, 'contact_modes_in_path')} "
                     f"| {raw_and_simplified(good, 'distinct_contact_states')} "
                     f"| {raw_and_simplified(good, 'finger_states' if name.startswith('p6') else 'motion_states')} "
                     f"| {p_modes} |{rate}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=parse_problems, default=sorted(PROBLEMS.glob("p*.toml")),
                        help="comma-separated problem names or prefixes, e.g. p1,p2 (default: all)")
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="e.g. 0-9 or 0,3,5 (default 0-9)")
    parser.add_argument("--rate-seeds", type=parse_seeds, default=[],
                        help="also report the success rate over these seeds with its 95 %% Wilson interval")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per run (default 60)")
    parser.add_argument("--restarts", action="store_true",
                        help="plan with restarts (the product's default) instead of the paper's single tree")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, help="worker processes of a local cluster (default: CPU count)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--out", type=Path, help="write the run records to this JSON file")
    args = parser.parse_args()
    if not args.time_limit > 0 or (args.jobs is not None and args.jobs < 1):
        parser.error("--time-limit must be > 0 and --jobs >= 1")
    seeds = sorted(set(args.seeds) | set(args.rate_seeds))
    runs = make_runs(args.problems, seeds, args.time_limit, {"restarts": args.restarts})
    records = run_all(runs, args.jobs, args.scheduler)
    command = shlex.join(["python", "benchmarks/table1.py", *sys.argv[1:]])
    names = sorted({r["task"] for r in records})
    criterion = "restarts (the defaults)" if args.restarts else "the paper's criterion: one tree per run"
    print(f"Table I, ours vs the paper, under {criterion}.")
    print("\n".join(table(records, names, args.seeds, args.rate_seeds)))
    print(f"\nmachine: {machine()}\ncommand: {command}")
    failed = [r for r in records if not succeeded(r) and r["seed"] in args.seeds]
    if failed:
        print("\nfailed runs:")
        for r in failed:
            print(f"- {r['task']} seed {r['seed']}: {failure_text(r)}")
    if args.out:
        args.out.write_text(json.dumps({"command": command, "machine": machine(), "time_limit_s": args.time_limit,
                                        "restarts": args.restarts, "runs": records}, indent=1) + "\n")
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
