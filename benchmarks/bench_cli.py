"""Start-up of the command line: the wall time of `cmg-ompl plan` on problem 1 against a bare import of OMPL.

Paired runs, A then B, each a fresh process:
  A: python -c "import ompl.base, ompl.geometric, numpy"
  B: python -m cmg_ompl plan problems/p1_move_pivot.toml   (the `cmg-ompl` console script runs the same main)
B runs this checkout's package (PYTHONPATH is set to it). Pairing keeps a change of the machine's load from
favouring one side. Both sides run with their bytecode cached, as after `pip install` (which compiles it):
PYTHONDONTWRITEBYTECODE is dropped from the children's environment, so the warm-up run writes the package's
__pycache__ (an environment that sets it would otherwise recompile every module on every run, about 0.1 s).
Prints both medians, the ratio B/A (issue 19 asks for at most 2) and the machine.

  python benchmarks/bench_cli.py [--pairs 10] [PROBLEM.toml]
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
    parser.add_argument("--pairs", type=int, default=10, help="A, B pairs of runs (default 10)")
    args = parser.parse_args()
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    plan = [sys.executable, "-m", "cmg_ompl", "plan", args.problem]
    wall_time(plan, env)  # warm the file cache and the bytecode of both sides
    wall_time(BARE, env)
    bare, planned = [], []
    for _ in range(args.pairs):
        bare.append(wall_time(BARE, env))
        planned.append(wall_time(plan, env))
    a, b = statistics.median(bare), statistics.median(planned)
    print(f"A  {' '.join(BARE[1:])!s:<60} median {a:.3f} s")
    print(f"B  {'-m cmg_ompl plan ' + args.problem:<60} median {b:.3f} s")
    print(f"ratio B/A {b / a:.2f} over {args.pairs} pairs (target <= 2)")
    print(f"machine: {machine()}; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"Python {sys.version.split()[0]}")


if __name__ == "__main__":
    main()
