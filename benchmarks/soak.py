"""Soak run: many consecutive CMGPlanner solves in one process, watching the resident memory.

One SimpleSetup (cmg_ompl.make_setup) serves every solve: ss.clear(), a fresh CMGPlanner set on it, ss.solve(5.0).
The resident set size (VmRSS of /proc/self/status, after a garbage collection) is printed at the start, every 50
solves and at the end, with the growth from the start and from the first checkpoint (after the allocators warmed
up). A leak shows as growth that keeps rising from checkpoint to checkpoint.

Run from the repository root: python -m benchmarks.soak [--solves 200] [--problem p2]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ompl import base as ob  # noqa: E402
from ompl import util as ou  # noqa: E402

from cmg_ompl import CMGPlanner, load_problem, make_setup  # noqa: E402

PROBLEMS_DIR = Path(__file__).resolve().parent.parent / "problems"
CHECKPOINT = 50


def rss_mb() -> float:
    """The process's resident set size in MB (VmRSS of /proc/self/status), after a garbage collection."""
    gc.collect()
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS line in /proc/self/status")


def problem_path(name: str) -> Path:
    """A task file given as a path or as the prefix of a file in problems/ (p2 -> problems/p2_pick_blade.toml)."""
    if Path(name).is_file():
        return Path(name)
    matches = sorted(PROBLEMS_DIR.glob(f"{name}*.toml"))
    if len(matches) != 1:
        raise SystemExit(f"--problem {name}: expected one task file in {PROBLEMS_DIR} starting with it, "
                         f"found {len(matches)}")
    return matches[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--solves", type=int, default=200, help="number of consecutive solves (default 200)")
    parser.add_argument("--problem", default="p2", help="task file or its prefix in problems/ (default p2)")
    parser.add_argument("--time-limit", type=float, default=5.0, help="seconds per solve (default 5)")
    args = parser.parse_args(argv)

    ou.setLogLevel(ou.LOG_WARN)            # no "Solution found" line per solve
    problem = load_problem(problem_path(args.problem))
    ss = make_setup(problem)
    solved = 0
    start = rss_mb()
    warm = None
    print(f"{problem.name}: {args.solves} solves, {args.time_limit:g} s limit each")
    print(f"start      RSS {start:8.1f} MB")
    began = time.perf_counter()
    for i in range(1, args.solves + 1):
        ss.clear()
        planner = CMGPlanner(ss.getSpaceInformation(), problem, seed=i)
        ss.setPlanner(planner)
        status = ss.solve(args.time_limit)
        solved += status.getStatus() == ob.PlannerStatus.EXACT_SOLUTION
        if i % CHECKPOINT == 0 or i == args.solves:
            now = rss_mb()
            warm = now if warm is None else warm
            print(f"solve {i:4d} RSS {now:8.1f} MB  ({now - start:+.1f} MB from start, "
                  f"{now - warm:+.1f} MB from solve {min(CHECKPOINT, args.solves)})  solved {solved}/{i}")
    end = rss_mb()
    elapsed = time.perf_counter() - began
    print(f"end        RSS {end:8.1f} MB  growth {end - start:+.1f} MB from start, {end - warm:+.1f} MB after "
          f"warm-up; {elapsed / args.solves:.3f} s per solve")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
