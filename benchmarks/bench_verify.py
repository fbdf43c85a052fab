"""Verification time per plan, and the verifier's geometry against the planner's per call, on the seed-0 plans of
problems/*.toml and examples/*.toml stored for the tests (tests/data/verifier_plans.json.gz).

Per plan: the median over REPEATS of the wall time of verify(); per pose of the plan: the mean time of
verifier_geometry.penetration and .contacts against Environment.penetration and .contacts (a fresh pose each
call, so that the Environment's last-pose memory does not answer).

Run from the repository root: python -m benchmarks.bench_verify
"""

from __future__ import annotations

import gzip
import json
import statistics
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from cmg_ompl import verifier_geometry  # noqa: E402
from cmg_ompl.loader import load_problem  # noqa: E402
from cmg_ompl.trajectory import Trajectory  # noqa: E402
from cmg_ompl.verifier import verify  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PLANS = ROOT / "tests" / "data" / "verifier_plans.json.gz"
REPEATS = 3


def per_call_us(call, poses) -> float:
    """Mean wall time of call(q) over the poses, in microseconds."""
    start = time.perf_counter()
    for q in poses:
        call(q)
    return (time.perf_counter() - start) / len(poses) * 1e6


def main() -> None:
    with gzip.open(PLANS, "rt") as stream:
        texts = json.load(stream)["seed 0"]
    files = {path.stem: path for path in [*sorted((ROOT / "problems").glob("*.toml")),
                                          *sorted((ROOT / "examples").glob("*.toml"))]}
    print(f"{'plan':<22}{'steps':>6}{'verify s':>10}{'pen us (ours/planner)':>24}{'contacts us (ours/planner)':>29}")
    for name, text in texts.items():
        problem, trajectory = load_problem(files[name]), Trajectory.from_json(text, name)
        times = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            verify(problem, trajectory)
            times.append(time.perf_counter() - start)
        poses = [np.array(step.q) for step in trajectory.steps]
        fresh = [q + (1e-13, 0.0, 0.0) for q in poses]
        env = problem.environment
        ours_pen = per_call_us(lambda q: verifier_geometry.penetration(problem, q), poses)
        theirs_pen = per_call_us(lambda q: env.penetration(problem.obj, q), fresh)
        ours_con = per_call_us(lambda q: verifier_geometry.contacts(problem, q), poses)
        theirs_con = per_call_us(lambda q: env.contacts(problem.obj, q), poses)
        print(f"{name:<22}{len(poses):>6}{statistics.median(times):>10.3f}"
              f"{f'{ours_pen:.0f} / {theirs_pen:.0f}':>24}{f'{ours_con:.0f} / {theirs_con:.0f}':>29}")


if __name__ == "__main__":
    main()
