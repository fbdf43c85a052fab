"""Why problem 7 fails when it does: the way the block turns into the passage decides the run.

The 1 x 2 block must lie sideways (theta = +-pi/2) to pass the 1.3-high passage. Past it, the only turn the right
column allows is the ladder turn against the right wall, a quarter turn counter-clockwise: from -pi/2 it ends
upright at theta = 0, the goal's orientation; from +pi/2 at theta = pi, which is not in the goal (tolerance 0.2).

Part 1 runs the planner from the task's start with default parameters and reports, per seed, whether it solved
and the orientation of the first node inside the passage (x in [-0.8, 0.8]), if any.
Part 2 starts the planner at the passage entrance lying at -pi/2 and at +pi/2, and at the dead end (upright at the
goal's x, theta = pi), with the task's node limit, and reports how often it reaches the goal and how many
extensions it needed.

Run from the repository root: python -m benchmarks.p7_passage [--seeds 0-29] [--start-seeds 0-9]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks.bench_mechanics import machine  # noqa: E402
from cmg_ompl.sweep import parse_seeds  # noqa: E402
from cmg_ompl.loader import load_problem  # noqa: E402
from cmg_ompl.search import Search  # noqa: E402
from cmg_ompl.settings import Settings  # noqa: E402

TASK = Path(__file__).resolve().parent.parent / "problems" / "p7_planar_passage.toml"
TIME_LIMIT = 60.0
STARTS = {
    "entrance, lying at -pi/2": (-1.4, 0.5, -math.pi / 2),
    "entrance, lying at +pi/2": (-1.1, 0.8, math.pi / 2),
    "dead end, upright at theta = pi": (2.1, 1.02, math.pi),
}


def run(problem, seed: int, start=None) -> Search:
    """One planner run with default parameters and the task's node limit."""
    search = Search(problem, Settings(seed=seed, max_nodes=problem.max_nodes or Settings.max_nodes), start=start)
    deadline = time.perf_counter() + TIME_LIMIT
    search.run(lambda: time.perf_counter() > deadline)
    return search


def passage_entry(search: Search) -> str:
    """'-pi/2' or '+pi/2': the orientation of the first tree node inside the passage; 'none' if no node is."""
    for node in search.tree.nodes:
        if -0.8 < node.q[0] < 0.8:
            return "-pi/2" if math.sin(node.q[2]) < 0.0 else "+pi/2"
    return "none"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0-29", help="seeds of part 1 (default 0-29)")
    parser.add_argument("--start-seeds", default="0-9", help="seeds of part 2 (default 0-9)")
    args = parser.parse_args()
    problem = load_problem(TASK)

    print("| first passage node | runs | solved |\n|---|---:|---:|")
    outcomes: dict[str, list[bool]] = {}
    for seed in parse_seeds(args.seeds):
        search = run(problem, seed)
        outcomes.setdefault(passage_entry(search), []).append(search.solved)
    for entry, solved in sorted(outcomes.items()):
        print(f"| {entry} | {len(solved)} | {sum(solved)} |")

    print("\n| start | solved | median extensions (solved runs) |\n|---|---:|---:|")
    seeds = parse_seeds(args.start_seeds)
    for name, start in STARTS.items():
        runs = [run(problem, seed, np.array(start)) for seed in seeds]
        used = [s.extensions for s in runs if s.solved]
        median = f"{statistics.median(used):g}" if used else "-"
        print(f"| {name} {start[:2]} | {len(used)}/{len(runs)} | {median} |")
    print(f"\nmachine: {machine()}")


if __name__ == "__main__":
    main()
