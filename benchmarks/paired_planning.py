"""Planning time of this checkout against other code, paired: one worker process per side, each asked in turn to
plan the same task and seed, alternating which side goes first (A B B A ...) so that a drift in the machine's speed
hits both alike; one tree (restarts off), no simplification, the best of --repeats runs per side. Prints per seed
both times, tree sizes and the ratio, then per problem the medians and the median ratio. With --simplify, each side
times the simplification of its single-tree raw plan instead (planned once per seed, untimed), and the sizes are
the simplified plans' steps.

Run from the repository root, the other code checked out with `git worktree add --detach DIR COMMIT`:
  python benchmarks/paired_planning.py DIR [--problems p1,p5] [--seeds 0-4] [--repeats 3] [--simplify]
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

WORKER = """
import json, sys, time
try:
    from cmg_ompl.problem import load_problem  # code from before loader.py
except ImportError:
    from cmg_ompl.loader import load_problem
from cmg_ompl import api, simplify
api.plan(load_problem("problems/p1_move_pivot.toml"), seed=0, simplify=False, restarts=False)
problems, raw = {}, {}
for line in sys.stdin:
    task, seed, what = line.split()
    if task not in problems:
        problems[task] = load_problem(f"problems/{task}.toml")
    problem, seed = problems[task], int(seed)
    if what == "simplify" and (task, seed) not in raw:
        raw[task, seed] = api.plan(problem, seed=seed, simplify=False, restarts=False).trajectory
    start = time.perf_counter()
    if what == "simplify":
        size = len(simplify(problem, raw[task, seed], seed=seed).steps)
    else:
        size = len(api.plan(problem, seed=seed, simplify=False, restarts=False).poses)
    print(json.dumps([time.perf_counter() - start, size]), flush=True)
"""


class Worker:
    """A planning process on the code under root; with simplify, it times the simplification of raw plans."""

    def __init__(self, root: Path, simplify: bool = False) -> None:
        self.what = "simplify" if simplify else "plan"
        self.process = subprocess.Popen([sys.executable, "-c", WORKER], cwd=root, text=True, stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(root)})

    def plan(self, task: str, seed: int) -> tuple[float, int]:
        """(planning time, tree nodes) of problems/<task>.toml with this seed; with simplify, (simplification
        time, simplified steps)."""
        self.process.stdin.write(f"{task} {seed} {self.what}\n")
        self.process.stdin.flush()
        seconds, size = json.loads(self.process.stdout.readline())
        return seconds, size

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def paired(other: Worker, this: Worker, task: str, seed: int, repeats: int) -> tuple[tuple[float, int], ...]:
    """The best (time, nodes) of each side over repeats rounds, the first side alternating between rounds."""
    runs: dict[Worker, list[tuple[float, int]]] = {other: [], this: []}
    for round_ in range(repeats):
        for worker in ((other, this) if round_ % 2 == 0 else (this, other)):
            runs[worker].append(worker.plan(task, seed))
    return min(runs[other]), min(runs[this])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("other", type=Path, help="a checkout of the code to compare with")
    parser.add_argument("--problems", default="p1,p2,p3,p4,p5,p6,p7", help="comma-separated prefixes (default all)")
    parser.add_argument("--seeds", type=parse_seeds, default=list(range(5)), help="e.g. 0-4 (default)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per seed and side, the best kept (default 3)")
    parser.add_argument("--simplify", action="store_true", help="time the simplification of the raw plans instead")
    args = parser.parse_args()
    if not (args.other / "cmg_ompl").is_dir():
        parser.error(f"{args.other}: not a checkout of this project (no cmg_ompl/ in it)")
    prefixes = args.problems.split(",")
    tasks = sorted(p.stem for p in (ROOT / "problems").glob("p*.toml") if p.stem.split("_")[0] in prefixes)
    other, this = Worker(args.other.resolve(), args.simplify), Worker(ROOT, args.simplify)
    summary = []
    for task in tasks:
        ratios, olds, news = [], [], []
        for seed in args.seeds:
            old, new = paired(other, this, task, seed, args.repeats)
            ratios.append(new[0] / old[0])
            olds.append(old[0])
            news.append(new[0])
            unit = "steps" if args.simplify else "nodes"
            print(f"{task} seed {seed}: other {old[0]:.3f} s ({old[1]} {unit}), this {new[0]:.3f} s ({new[1]} {unit}), "
                  f"ratio {ratios[-1]:.2f}", flush=True)
        summary.append(f"{task}: other {statistics.median(olds):.3f} s, this {statistics.median(news):.3f} s, "
                       f"median ratio {statistics.median(ratios):.2f}")
    other.close()
    this.close()
    print("\n".join(summary))
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()
