"""The variant benchmark: each task's variant families (cmg_ompl.variants) planned with the default parameters.

Every variant of every task runs N seeds on Dask (cmg_ompl.sweep: a LocalCluster of --jobs processes, or
--scheduler); a run succeeds when it is solved and its plan verifies. Variants that cannot start or end are dropped
with the reason. Prints a Markdown table of success per family (and with --by-variant per variant), the machine
and the command; --out writes every run's record as JSON, --plot a picture of success and median time per family.

  python benchmarks/variants.py [TASK.toml ...] [--seeds 0-2] [--time-limit 60] [--families mirrored,friction]
                                [--jobs N | --scheduler ADDRESS] [--out variants.json] [--plot variants.png]
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.sweep import Progress, Run, parse_seeds, stream  # noqa: E402
from cmg_ompl.variants import FAMILIES, variants  # noqa: E402

DEFAULT_TASKS = sorted((ROOT / "problems").glob("p*.toml")) + sorted((ROOT / "examples").glob("*.toml"))


def variant_runs(paths: list[Path], families: list[str], seeds: list[int], time_limit: float
                 ) -> tuple[list[Run], dict[str, str], list[str]]:
    """The runs, the family of each variant by name, and the dropped variants with their reasons."""
    runs, family_of, dropped = [], {}, []
    for path in paths:
        task = tomllib.loads(path.read_text(encoding="utf-8"))
        for variant in variants(task, str(path), families):
            if variant.problem is None:
                dropped.append(f"{variant.name}: {variant.reason}")
                continue
            family_of[variant.name] = variant.family
            runs.extend(Run(variant.name, f"{path} [{variant.family}]", variant.task, seed, time_limit)
                        for seed in seeds)
    return runs, family_of, dropped


def succeeded(row: dict) -> bool:
    return row["solved"] is True and row["valid"] is True


def summary_rows(rows: list[dict], key) -> list[tuple[str, int, int, float]]:
    """(group, successes, runs, median planning time of the successes) per group, sorted by group."""
    groups = defaultdict(list)
    for row in rows:
        groups[key(row)].append(row)
    out = []
    for name in sorted(groups):
        good = [r for r in groups[name] if succeeded(r)]
        times = [r["planning_time_s"] for r in good]
        out.append((name, len(good), len(groups[name]), float(np.median(times)) if times else float("nan")))
    return out


def markdown(rows: list[dict], family_of: dict[str, str], by_variant: bool) -> list[str]:
    lines = ["| family | success | rate | median time (s) |", "|---|---:|---:|---:|"]
    for name, good, total, median in summary_rows(rows, lambda r: family_of[r["task"]]):
        lines.append(f"| {name} | {good}/{total} | {100 * good / total:.0f} % | {median:.2f} |")
    if by_variant:
        lines += ["", "| variant | success | median time (s) |", "|---|---:|---:|"]
        for name, good, total, median in summary_rows(rows, lambda r: r["task"]):
            lines.append(f"| {name} | {good}/{total} | {median:.2f} |")
    return lines


def plot(rows: list[dict], family_of: dict[str, str], path: Path) -> None:
    """Success rate and median time per family, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = summary_rows(rows, lambda r: family_of[r["task"]])
    names = [d[0] for d in data]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 0.45 * len(names) + 1.5), sharey=True)
    y = np.arange(len(names))
    left.barh(y, [100 * d[1] / d[2] for d in data], color="tab:green")
    left.axvline(90, color="0.4", linestyle="--", linewidth=1)
    left.set(xlim=(0, 100), xlabel="success (%)", yticks=y, yticklabels=names)
    right.barh(y, [d[3] for d in data], color="tab:blue")
    right.set(xlabel="median planning time of successes (s)")
    left.invert_yaxis()
    fig.suptitle("Variant families, default parameters")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path, default=DEFAULT_TASKS)
    parser.add_argument("--seeds", type=parse_seeds, default=[0, 1, 2], help="e.g. 0-2 (default) or 0,5")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per run (default 60)")
    parser.add_argument("--families", default=",".join(FAMILIES), help="comma-separated (default: all)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, help="worker processes of a local cluster (default: CPU count)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--by-variant", action="store_true", help="also print one row per variant")
    parser.add_argument("--out", type=Path, help="write the run records to this JSON file")
    parser.add_argument("--plot", type=Path, help="draw success and median time per family here")
    args = parser.parse_args()
    families = [f for f in args.families.split(",") if f]
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        parser.error(f"unknown family {unknown[0]!r}; known: {', '.join(FAMILIES)}")
    runs, family_of, dropped = variant_runs(args.tasks, families, args.seeds, args.time_limit)
    for reason in dropped:
        print(f"dropped {reason}", file=sys.stderr)
    progress = Progress(total=len(runs))
    rows = []
    for row in stream(runs, jobs=args.jobs, scheduler=args.scheduler):
        row.pop("trajectory", None)
        rows.append(row)
        progress.count(row)
        print(f"\r{progress.line()}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    command = shlex.join(["python", "benchmarks/variants.py", *sys.argv[1:]])
    print("\n".join(markdown(rows, family_of, args.by_variant)))
    print(f"\nmachine: {machine()}; {len(dropped)} variants dropped\ncommand: {command}")
    failed = [r for r in rows if not succeeded(r)]
    for r in sorted(failed, key=lambda r: (r["task"], r["seed"])):
        print(f"- failed: {r['task']} seed {r['seed']}: {r['error'] or ('invalid' if r['solved'] else 'not solved')}")
    if args.out:
        args.out.write_text(json.dumps({"command": command, "machine": machine(), "dropped": dropped,
                                        "runs": rows}, indent=1) + "\n")
        print(f"wrote {args.out}", file=sys.stderr)
    if args.plot:
        plot(rows, family_of, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)


if __name__ == "__main__":
    main()
