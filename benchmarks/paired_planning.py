"""Planning time of this checkout against other code, paired: each seed planned by the other code, then by this one,
in fresh processes, one tree (restarts off), no simplification, the best of --repeats runs each after a warm-up
plan. Prints per seed both times, tree sizes and the ratio, then per problem the medians and the median ratio.

Run from the repository root, the other code checked out with `git worktree add --detach DIR COMMIT`:
  python benchmarks/paired_planning.py DIR [--problems p1,p5] [--seeds 0-4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402

CHILD = """
import json, sys, time
try:
    from cmg_ompl.problem import load_problem  # code from before loader.py
except ImportError:
    from cmg_ompl.loader import load_problem
from cmg_ompl import api
problem, seed, repeats = load_problem(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
api.plan(load_problem(sys.argv[4]), seed=0, simplify=False, restarts=False)
times = []
for _ in range(repeats):
    start = time.perf_counter()
    result = api.plan(problem, seed=seed, simplify=False, restarts=False)
    times.append(time.perf_counter() - start)
print(json.dumps([min(times), len(result.poses)]))
"""


def timed(root: Path, task: str, seed: int, repeats: int) -> tuple[float, int]:
    """(best planning time, tree nodes) of the code under root on problems/<task>.toml."""
    problems = root / "problems"
    out = subprocess.run([sys.executable, "-c", CHILD, str(problems / f"{task}.toml"), str(seed), str(repeats),
                          str(problems / "p1_move_pivot.toml")], cwd=root, env={**os.environ, "PYTHONPATH": str(root)},
                         capture_output=True, text=True, check=True)
    best, nodes = json.loads(out.stdout.strip().splitlines()[-1])
    return best, nodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("other", type=Path, help="a checkout of the code to compare with")
    parser.add_argument("--problems", default="p1,p2,p3,p4,p5,p6,p7", help="comma-separated prefixes (default all)")
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(5)), help="e.g. 0-4 (default)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per seed and side, the best kept (default 3)")
    args = parser.parse_args()
    prefixes = args.problems.split(",")
    tasks = sorted(p.stem for p in (ROOT / "problems").glob("p*.toml") if p.stem.split("_")[0] in prefixes)
    summary = []
    for task in tasks:
        ratios, olds, news = [], [], []
        for seed in args.seeds:
            old = timed(args.other.resolve(), task, seed, args.repeats)
            new = timed(ROOT, task, seed, args.repeats)
            ratios.append(new[0] / old[0])
            olds.append(old[0])
            news.append(new[0])
            print(f"{task} seed {seed}: other {old[0]:.3f} s ({old[1]} nodes), this {new[0]:.3f} s ({new[1]} nodes), "
                  f"ratio {ratios[-1]:.2f}", flush=True)
        summary.append(f"{task}: other {statistics.median(olds):.3f} s, this {statistics.median(news):.3f} s, "
                       f"median ratio {statistics.median(ratios):.2f}")
    print("\n".join(summary))
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()
