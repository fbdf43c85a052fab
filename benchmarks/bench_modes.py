"""Median time of enumerate_modes on realistic and random contact sets (n = 2, 4, 8).

Run from the repository root: python -m benchmarks.bench_modes
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from cmg_ompl.modes import enumerate_modes  # noqa: E402

FLOOR, LEFT_WALL, RISER = (0.0, 1.0), (1.0, 0.0), (-1.0, 0.0)

REALISTIC = {
    2: ("blade on a table", [(-1, -0.2), (1, -0.2)], [FLOOR, FLOOR]),
    4: (
        "box on a floor against a wall",
        [(-0.5, -0.5), (0.5, -0.5), (-0.5, -0.5), (-0.5, 0.5)],
        [FLOOR, FLOOR, LEFT_WALL, LEFT_WALL],
    ),
    8: (
        "stepped block on a stair against a wall",
        [(-1, -1), (-0.5, -1), (-0.5, -1), (-0.5, -0.5), (-0.5, -0.5), (0, -0.5), (-1, -1), (-1, 0)],
        [FLOOR, FLOOR, RISER, RISER, FLOOR, FLOOR, LEFT_WALL, LEFT_WALL],
    ),
}


def median_us(points, normals, repeats: int = 300) -> float:
    """Median wall time of one enumerate_modes call, in microseconds."""
    enumerate_modes(points, normals)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        enumerate_modes(points, normals)
        samples.append(time.perf_counter() - start)
    return 1e6 * float(np.median(samples))


def random_set(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n contacts with points uniform in [-1, 1]^2 and normals within 60 degrees of up (supporting contacts)."""
    angles = rng.uniform(np.pi / 6, 5 * np.pi / 6, n)
    return rng.uniform(-1, 1, (n, 2)), np.column_stack([np.cos(angles), np.sin(angles)])


def main() -> None:
    rng = np.random.default_rng(0)
    for n, (name, points, normals) in REALISTIC.items():
        modes = enumerate_modes(points, normals)
        print(f"n = {n}  {name:45s} {len(modes):4d} modes  median {median_us(points, normals):8.1f} us")
    for n in (2, 4, 8):
        sets = [random_set(rng, n) for _ in range(20)]
        times = [median_us(p, q, repeats=50) for p, q in sets]
        counts = [len(enumerate_modes(p, q)) for p, q in sets]
        label = "random (20 sets, median of medians)"
        print(f"n = {n}  {label:45s} {int(np.median(counts)):4d} modes  median {np.median(times):8.1f} us")


if __name__ == "__main__":
    main()
