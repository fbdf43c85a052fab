"""Soak runs: many consecutive CMGPlanner solves in one process, watching the resident memory; or (--cli N) the
first N fuzzed task files of tests/test_robustness.py through `cmg-ompl plan --time-limit 1`, each in its own process.

One SimpleSetup (cmg_ompl.make_setup) serves every solve: ss.clear(), a fresh CMGPlanner set on it, ss.solve(5.0).
The resident set size (VmRSS of /proc/self/status, after a garbage collection) is printed at the start, every 50
solves and at the end, with the growth from the start and from the first checkpoint (after the allocators warmed
up). A leak shows as growth that keeps rising from checkpoint to checkpoint.

--cli N: each run must end in exit 0, 1 or 2 with no traceback; exit 2 with one error line and no plan file, 0 or 1
with a complete one, and no other file left beside it (test_robustness.plan_from_the_command_line). Prints the count
of each exit status, the time per run and every run that broke a rule.

Run from the repository root: python -m benchmarks.soak [--solves 200] [--problem p2] | [--cli 200]
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ompl import base as ob  # noqa: E402
from ompl import util as ou  # noqa: E402

from cmg_ompl import CMGPlanner, load_problem, make_setup  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
PROBLEMS_DIR = REPO / "problems"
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


def command_line_soak(count: int) -> int:
    """The first `count` fuzzed task files through `python -m cmg_ompl plan` (module docstring); 0 when every run
    kept the rules, else 1."""
    sys.path.insert(0, str(REPO / "tests"))
    from test_robustness import fuzz_mutants, plan_from_the_command_line, toml_text

    env = dict(os.environ, PYTHONPATH=str(REPO))

    def run(argv: list[str]) -> tuple[int, str]:
        done = subprocess.run([sys.executable, "-m", "cmg_ompl", *argv], env=env, capture_output=True, text=True,
                              timeout=120)
        return done.returncode, done.stderr

    statuses: dict[int, int] = {}
    broken = []
    began = time.perf_counter()
    mutants = fuzz_mutants()[:count]
    with tempfile.TemporaryDirectory() as scratch:
        for index, (label, data) in enumerate(mutants):
            folder = Path(scratch) / f"mutant{index}"
            folder.mkdir()
            path = folder / "task.toml"
            path.write_text(toml_text(data), encoding="utf-8")
            try:
                status, err = plan_from_the_command_line(path, folder / "plan.json", run)
                if status == 2 and len(err.splitlines()) != 1:
                    raise AssertionError(f"exit 2 with {len(err.splitlines())} lines on stderr: {err!r}")
            except (AssertionError, subprocess.TimeoutExpired) as error:
                broken.append((index, label, str(error)))
                status = -1
            statuses[status] = statuses.get(status, 0) + 1
    elapsed = time.perf_counter() - began
    print(f"{len(mutants)} fuzzed task files through cmg-ompl plan --time-limit 1: "
          + ", ".join(f"exit {s}: {n}" for s, n in sorted(statuses.items()) if s >= 0)
          + f"; broken {len(broken)}; {elapsed / max(1, len(mutants)):.2f} s per run")
    for index, label, error in broken:
        print(f"mutant {index} ({label}): {error}")
    return 1 if broken else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--solves", type=int, default=200, help="number of consecutive solves (default 200)")
    parser.add_argument("--problem", default="p2", help="task file or its prefix in problems/ (default p2)")
    parser.add_argument("--time-limit", type=float, default=5.0, help="seconds per solve (default 5)")
    parser.add_argument("--cli", type=int, metavar="N", help="instead: N fuzzed task files through cmg-ompl plan")
    args = parser.parse_args(argv)
    if args.cli is not None:
        return command_line_soak(args.cli)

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
