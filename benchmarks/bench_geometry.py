"""Median time of the geometry queries in the P7 world (docs/original_code.md §1.9): contacts, penetration, the
swept bound of one integration step's depth, finger squares.

Run from the repository root: python -m benchmarks.bench_geometry
Against other code (a checkout or `git worktree add --detach DIR COMMIT`), contacts and penetration at one pose,
the two alternated in one process, median ratio of paired rounds: python -m benchmarks.bench_geometry --against DIR
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from cmg_ompl.contacts import Environment  # noqa: E402
from cmg_ompl.polygons import Polygon  # noqa: E402

P7_BOXES = [(-4.5, -4.0, 4.5, -2.5), (-4.5, -2.5, -3.0, 4.0), (-1.0, -2.5, 3.0, 0.0), (3.0, -2.5, 4.5, 4.0),
            (-1.2, 1.3, 1.2, 4.0), (-4.5, 4.0, 4.5, 5.5)]
LEAN = 0.5 * math.cos(math.pi / 4) + 1.0 * math.sin(math.pi / 4)  # half the width of the 1 x 2 box at 45 degrees
POSES = {
    "start (free)": (-2.0, -1.25, 0.0),
    "goal (free)": (2.1, 2.75, 0.0),
    "on the floor": (-2.0, -1.5, 0.0),
    "in the corner": (-2.5, -1.5, 0.0),
    "leaning on the wall": (-3.0 + LEAN, 1.0, math.pi / 4),
    "lying in the passage": (0.0, 0.5, math.pi / 2),
}
CALLS, REPEATS = 2000, 9


def median_us(call, poses) -> float:
    """Median over REPEATS runs of the mean wall time of call(q), in microseconds, cycling through poses (so
    that no call repeats the pose before it: the environment keeps the last pose's pass)."""
    runs = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(CALLS // len(poses)):
            for q in poses:
                call(q)
        runs.append((time.perf_counter() - start) / (CALLS // len(poses) * len(poses)))
    return float(np.median(runs)) * 1e6


def _world(root: Path):
    """The P7 environment and box of the cmg_ompl found under root, imported afresh."""
    for name in [m for m in sys.modules if m == "cmg_ompl" or m.startswith("cmg_ompl.")]:
        del sys.modules[name]
    sys.path.insert(0, str(root))
    try:
        contacts, polygons = importlib.import_module("cmg_ompl.contacts"), importlib.import_module("cmg_ompl.polygons")
    finally:
        sys.path.pop(0)
    return contacts.Environment([polygons.Polygon.aabb(*b) for b in P7_BOXES]), polygons.Polygon.box(1.0, 2.0)


def paired(other: Path, rounds: int = 7, calls: int = 150) -> None:
    """Per pose: the median µs of contacts + penetration at one pose for the other code and this checkout, and
    the median of their paired ratios."""
    worlds = {"other": _world(other), "this": _world(Path(__file__).resolve().parent.parent)}

    def timed(world, q) -> float:
        env, obj = world
        poses = [np.array(q), np.array(q) + [1e-12, 0.0, 0.0]]
        start = time.perf_counter()
        for _ in range(calls):
            for p in poses:
                env.penetration(obj, p)
                env.contacts(obj, p)
        return (time.perf_counter() - start) / (2 * calls) * 1e6

    print(f"{'pose':<22}{'other us':>10}{'this us':>10}{'ratio':>8}   (median of {rounds} paired rounds)")
    for name, q in POSES.items():
        times = np.array([[timed(worlds[k], q) for k in ("other", "this")] for _ in range(rounds)])
        ratio = np.median(times[:, 1] / times[:, 0])
        print(f"{name:<22}{np.median(times[:, 0]):>10.1f}{np.median(times[:, 1]):>10.1f}{ratio:>8.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--against", type=Path, metavar="DIR", help="a checkout of the code to compare with")
    args = parser.parse_args()
    if args.against:
        paired(args.against)
        return
    env = Environment([Polygon.aabb(*b) for b in P7_BOXES])
    obj = Polygon.box(1.0, 2.0)
    small = np.ones((4, 2))
    print(f"machine reference, one numpy add of two 4 x 2 arrays: {median_us(lambda q: small + small, [0]):.2f} us")
    step = np.array([0.15, 0.0, 0.1])  # about an integration step: h = 0.2 of translation and turn
    print(f"{'pose':<22}{'contacts':>9}{'contacts us':>13}{'penetration us':>16}{'both, one pose us':>19}"
          f"{'swept step us':>15}")
    for name, q in POSES.items():
        poses = [np.array(q), np.array(q) + [1e-12, 0.0, 0.0]]  # the same contacts, a fresh pass each call
        count = len(env.contacts(obj, poses[0]))
        contacts = median_us(lambda p: env.contacts(obj, p), poses)
        penetration = median_us(lambda p: env.penetration(obj, p), poses)
        both = median_us(lambda p: (env.penetration(obj, p), env.contacts(obj, p)), poses)
        swept = median_us(lambda p: env.swept_penetration(obj, p, step), poses)
        print(f"{name:<22}{count:>9}{contacts:>13.1f}{penetration:>16.1f}{both:>19.1f}{swept:>15.1f}")
    one, two = np.array([[-2.5, -1.25]]), np.array([[-2.5, -1.25], [-1.5, -1.25]])
    print(f"square_clear, 1 square of 0.15: {median_us(lambda c: env.square_clear(c, 0.15), [one]):.1f} us")
    print(f"square_clear, 2 squares of 0.2: {median_us(lambda c: env.square_clear(c, 0.2), [two]):.1f} us")


if __name__ == "__main__":
    main()
