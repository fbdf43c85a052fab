"""Regenerate the README gallery: one picture per benchmark problem and GIFs for P1, P2 and P5, under docs/.

Each problem is planned with the default parameters from seed 0 upward until a seed solves it (at most --tries
seeds); the plan is verified before it is drawn. Run from the repository root:
  python -m benchmarks.gallery [--problems p1,p2,...] [--tries 5] [--time-limit 60] [--out docs]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ompl import util as ou  # noqa: E402

from cmg_ompl import load_problem, plan, verify  # noqa: E402
from cmg_ompl.plot import animate, draw_plan  # noqa: E402

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
ANIMATED = ("p1", "p2", "p5")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", default="p1,p2,p3,p4,p5,p6,p7")
    parser.add_argument("--tries", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--out", default="docs")
    args = parser.parse_args()
    ou.setLogLevel(ou.LOG_WARN)
    out = Path(args.out)
    out.mkdir(exist_ok=True)
    for short in args.problems.split(","):
        path = next(PROBLEMS.glob(f"{short}_*.toml"))
        problem = load_problem(path)
        for seed in range(args.tries):
            trajectory = plan(problem, seed=seed, time_limit=args.time_limit).trajectory
            if trajectory.solved and verify(problem, trajectory).valid:
                break
        status = "solved" if trajectory.solved else "NOT solved"
        draw_plan(problem, trajectory, out / f"{problem.name}.png")
        if short in ANIMATED:
            animate(problem, trajectory, out / f"{problem.name}.gif")
        print(f"{problem.name}: seed {seed}, {status}, {len(trajectory.steps)} steps -> {out}/{problem.name}.png")


if __name__ == "__main__":
    main()
