"""Median cost of the planner's inner operations, in one Markdown table with the speed targets next to them.

Measured (wall time per call, median over --repeat timed calls after a warm-up call):
  * enumerate_modes on the realistic contact sets of bench_modes (n = 2, 4, 8 contacts);
  * closest_feasible_velocity per QP backend (daqp, proxqp, quadprog) on the cases of bench_qp: vertical plane with
    2 fingers and 2 or 4 environment contacts, tabletop with 1 finger (on the block's right side) and 2 contacts;
    the samples cycle over every enumerated mode and 3 desired twists of length 0.2;
  * static equilibrium (the LP of equilibrium, solver-independent) on the two vertical cases;
  * one forward-integration step: forward_integrate on problem 1, the block pushed along the floor toward the wall
    by a finger on its right side under mode ('left', 'left') (the floor contacts slide along -x), from the start
    to x = 1.2; the total time of a run divided by its number of motion steps;
  * Environment.contacts on problem 7 at the poses of bench_geometry (free and touching); each sample alternates
    the pose with a copy shifted by 1e-12 so that no call repeats the previous pose (the environment caches it).

Run from the repository root: python -m benchmarks.bench_mechanics [--repeat N]
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks.bench_geometry import POSES  # noqa: E402
from benchmarks.bench_modes import REALISTIC  # noqa: E402
from benchmarks.bench_qp import (BACKENDS, ENV, FINGER_NORMALS, FINGER_POINTS, TABLETOP, VERTICAL,  # noqa: E402
                                  closest_feasible_velocity, rest_residual)
from cmg_ompl.fingers import Finger  # noqa: E402
from cmg_ompl.integrate import World, forward_integrate  # noqa: E402
from cmg_ompl.mechanics import Physics  # noqa: E402
from cmg_ompl.modes import enumerate_modes  # noqa: E402
from cmg_ompl.loader import load_problem  # noqa: E402

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
MODE_TARGETS = {2: None, 4: 1000.0, 8: 5000.0}
QP_TARGET, STEP_TARGET, CONTACTS_TARGET = 50.0, 150.0, 100.0
PUSH_FINGER = Finger(0, 1, (0.5, 0.0), (-1.0, 0.0))   # P1 block: middle of the right side, pushing toward -x
PUSH_TARGET = np.array([1.2, 0.5, 0.0])


def cycled_median_us(calls, repeat: int) -> float:
    """Median wall time in microseconds of max(repeat, len(calls)) calls taken in turn from calls (each warmed up)."""
    for call in calls:
        call()
    samples = []
    for call in itertools.islice(itertools.cycle(calls), max(repeat, len(calls))):
        start = time.perf_counter()
        call()
        samples.append(time.perf_counter() - start)
    return 1e6 * float(np.median(samples))


def mode_rows(repeat: int) -> list[tuple]:
    rows = []
    for n, (name, points, normals) in REALISTIC.items():
        count = len(enumerate_modes(points, normals))
        rows.append((f"enumerate_modes, n = {n}", f"{name}, {count} modes",
                     cycled_median_us([lambda: enumerate_modes(points, normals)], repeat), MODE_TARGETS[n]))
    return rows


def qp_rows(repeat: int) -> list[tuple]:
    desired = [0.2 * d / np.linalg.norm(d) for d in np.random.default_rng(0).normal(size=(3, 3))]
    cases = [("vertical", VERTICAL, FINGER_POINTS, FINGER_NORMALS, *ENV[2], "2 fingers + 2 env"),
             ("vertical", VERTICAL, FINGER_POINTS, FINGER_NORMALS, *ENV[4], "2 fingers + 4 env"),
             ("tabletop", TABLETOP, FINGER_POINTS[1:], FINGER_NORMALS[1:], *ENV[2], "1 finger + 2 env")]
    rows = []
    for solver in BACKENDS:
        for plane, physics, f_points, f_normals, points, normals, label in cases:
            modes = enumerate_modes(points, normals)
            calls = [lambda mode=mode, v=v: closest_feasible_velocity(physics, f_points, f_normals, points, normals,
                                                                      mode, v, solver)
                     for mode in modes for v in desired]
            rows.append((f"closest_feasible_velocity, {solver}", f"{plane}, {label}, {len(modes)} modes x 3 twists",
                         cycled_median_us(calls, repeat), QP_TARGET))
    for n_env in (2, 4):
        points, normals = ENV[n_env]
        rows.append(("static equilibrium, LP", f"vertical, 2 fingers + {n_env} env",
                     cycled_median_us([lambda: rest_residual(VERTICAL, points, normals)], repeat), None))
    return rows


def integration_row(repeat: int) -> tuple:
    problem = load_problem(PROBLEMS / "p1_move_pivot.toml")
    world = World(problem.obj, problem.environment, Physics.from_problem(problem), problem)
    contacts = world.contacts(problem.start)

    def run():
        return forward_integrate(world, problem.start, PUSH_TARGET, [PUSH_FINGER], contacts, ("left", "left"))

    segment = run()
    runs = max(1, repeat // 10)
    per_step = []
    for _ in range(runs):
        start = time.perf_counter()
        segment = run()
        per_step.append((time.perf_counter() - start) / len(segment.solutions))
    case = f"P1 push along the floor, ('left', 'left'), {len(segment.solutions)} steps, {runs} runs"
    return "forward_integrate, per step", case, 1e6 * float(np.median(per_step)), STEP_TARGET


def contact_rows(repeat: int) -> list[tuple]:
    problem = load_problem(PROBLEMS / "p7_planar_passage.toml")
    env, obj = problem.environment, problem.obj
    rows = []
    for name, q in POSES.items():
        poses = [np.array(q), np.array(q) + [1e-12, 0.0, 0.0]]
        count = len(env.contacts(obj, poses[0]))
        calls = [lambda p=p: env.contacts(obj, p) for p in poses]
        rows.append(("environment.contacts, P7", f"{name}, {count} contact(s)", cycled_median_us(calls, repeat),
                     CONTACTS_TARGET))
    return rows


def machine() -> str:
    """The CPU model name from lscpu (else platform.processor()) and the number of logical CPUs."""
    try:
        lines = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines()
        model = next(line.split(":", 1)[1].strip() for line in lines if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        model = platform.processor() or "unknown CPU"
    return f"{model}, {os.cpu_count()} CPUs"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=300, help="timed calls per row (default 300)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    rows = [*mode_rows(args.repeat), *qp_rows(args.repeat), integration_row(args.repeat),
            *contact_rows(args.repeat)]
    print("| operation | case | median µs | target µs | meets |")
    print("|---|---|---:|---:|:---:|")
    for operation, case, median, target in rows:
        goal, ok = ("", "") if target is None else (f"< {target:g}", "yes" if median < target else "NO")
        print(f"| {operation} | {case} | {median:.1f} | {goal} | {ok} |")
    print(f"\nmachine: {machine()}; --repeat {args.repeat}")


if __name__ == "__main__":
    main()
