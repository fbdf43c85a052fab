"""Start-up of the command line: the wall time of `cmg-ompl plan` on problem 1 against a bare import of OMPL.

Rounds of runs, A, B, C, each a fresh process:
  A: python -c "import ompl.base, ompl.geometric, numpy"
  B: python -m cmg_ompl plan problems/p1_move_pivot.toml   (the `cmg-ompl` console script runs the same main)
  C: the same with --no-simplify (the plan as the search found it, without the simplification's time)
B and C run this checkout's package (PYTHONPATH is set to it). Interleaving keeps a change of the machine's load
from favouring one side. Every side runs with its bytecode cached, as after `pip install` (which compiles it):
PYTHONDONTWRITEBYTECODE is dropped from the children's environment, so the warm-up run writes the package's
__pycache__ (an environment that sets it would otherwise recompile every module on every run, about 0.1 s).
Prints the medians, the ratios B/A and C/A (issue 24 asks for B/A at most 2.5: the defaults, simplification
included) and the machine.

  python benchmarks/bench_cli.py [--rounds 10] [PROBLEM.toml]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(ROOT))

from benchmarks.bench_mechanics import machine  # noqa: E402

BARE = [sys.executable, "-c", "import ompl.base, ompl.geometric, numpy"]


def wall_time(command: list[str], env: dict[str, str]) -> float:
    """Seconds of one run of command in ROOT; a failure to run (exit status 2 or more) is an error."""
    started = time.perf_counter()
    completed = subprocess.run(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    elapsed = time.perf_counter() - started
    if completed.returncode >= 2:
        raise SystemExit(f"{' '.join(command)} failed ({completed.returncode}): {completed.stderr.strip()}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", nargs="?", default="problems/p1_move_pivot.toml", help="the task to plan")
    parser.add_argument("--rounds", type=int, default=10, help="rounds of runs (default 10)")
    args = parser.parse_args()
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    plan = [sys.executable, "-m", "cmg_ompl", "plan", args.problem]
    sides = {"A": BARE, "B": plan, "C": [*plan, "--no-simplify"]}
    for command in sides.values():  # warm the file cache and the bytecode of every side
        wall_time(command, env)
    times = {side: [] for side in sides}
    for _ in range(args.rounds):
        for side, command in sides.items():
            times[side].append(wall_time(command, env))
    medians = {side: statistics.median(values) for side, values in times.items()}
    for side, command in sides.items():
        print(f"{side}  {' '.join(command[1:])!s:<70} median {medians[side]:.3f} s")
    for side in "BC":
        print(f"ratio {side}/A {medians[side] / medians['A']:.2f} over {args.rounds} rounds (target <= 2.5 for B)")
    print(f"machine: {machine()}; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"Python {sys.version.split()[0]}")


if __name__ == "__main__":
    main()
