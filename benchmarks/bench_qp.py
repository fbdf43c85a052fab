"""Median time of the mechanics QPs per backend, 2 fingers with 2 and 4 environment contacts.

For every enumerated mode and a few desired twists it times
  * closest_feasible_velocity, vertical (force QP + velocity QP) and tabletop (coupled QP, twice if a limit binds);
  * the backend call alone on each assembled QP (the solver's share), and with the residual check;
  * the alternative for the vertical plane: one coupled QP in (v, forces) instead of the two separate ones;
  * static equilibrium, the LP of equilibrium (equilibrium.balance_residual at rest; the same for every backend).

Run from the repository root: python -m benchmarks.bench_qp
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: this checkout's packages, as with python -m
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from cmg_ompl import mechanics as m  # noqa: E402
from cmg_ompl import qp  # noqa: E402
from cmg_ompl.contact_models import PointFinger  # noqa: E402
from cmg_ompl.contact_qp import force_model, force_qp, velocity_qp, velocity_rows  # noqa: E402
from cmg_ompl.contacts import LocalContacts  # noqa: E402
from cmg_ompl.equilibrium import balance_residual, load_wrench  # noqa: E402
from cmg_ompl.modes import Mode, enumerate_modes  # noqa: E402
from cmg_ompl.planes import EPS, PLANES  # noqa: E402
from cmg_ompl.qp.problem import QP, assemble  # noqa: E402

BACKENDS = ("proxqp", "daqp", "quadprog")
FLOOR, LEFT_WALL = (0.0, 1.0), (1.0, 0.0)

VERTICAL = m.Physics(PLANES["vertical"], weight=10.0, mu_env=0.3, finger=PointFinger(0.8, 15.0),
                     ls_force=0.0, ls_moment=0.0)
BLOCK = [(-0.5, -0.2), (0.5, -0.2), (0.5, 0.2), (-0.5, 0.2)]
TABLETOP = m.Physics(PLANES["tabletop"], weight=10.0, mu_env=0.3, finger=PointFinger(0.8, 15.0),
                     ls_force=3.0, ls_moment=3.0 * m.mean_distance(BLOCK))

# A 1 x 0.4 block on the floor against a left wall, one finger on top and one on its right side.
FINGER_POINTS = np.array([(0.1, 0.2), (0.5, 0.0)])
FINGER_NORMALS = np.array([(0.0, -1.0), (-1.0, 0.0)])
ENV = {
    2: (np.array([(-0.5, -0.2), (0.5, -0.2)]), np.array([FLOOR, FLOOR])),
    4: (np.array([(-0.5, -0.2), (0.5, -0.2), (-0.5, -0.2), (-0.5, 0.2)]),
        np.array([FLOOR, FLOOR, LEFT_WALL, LEFT_WALL])),
}


def contact_pairs(points: np.ndarray, normals: np.ndarray) -> list:
    """(point, normal) pairs of plain floats from (k, 2) arrays."""
    return list(zip(points.tolist(), normals.tolist()))


def closest_feasible_velocity(physics, finger_points, finger_normals, points, normals, mode, v, solver) -> m.Solution:
    """mechanics.closest_feasible_velocity at theta 0, the contacts given as arrays, every gap 0."""
    env = LocalContacts(contact_pairs(points, normals), [0.0] * len(points))
    return m.closest_feasible_velocity(physics, 0.0, contact_pairs(finger_points, finger_normals), env, mode, v,
                                       solver=solver)


def rest_residual(physics, points, normals) -> float:
    """The equilibrium LP at rest: the fingers and the sticking env contacts against gravity."""
    return balance_residual(physics, FINGER_POINTS, FINGER_NORMALS, points, normals, (Mode.FIXED,) * len(points),
                            load_wrench(physics, 0.0, None))


def median_us(call, repeats: int) -> float:
    """Median wall time of call() in microseconds, after one warm-up call."""
    call()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        samples.append(time.perf_counter() - start)
    return 1e6 * float(np.median(samples))


def pooled_median_us(calls, repeats: int) -> float:
    """Median over all calls of their wall times (each call timed `repeats` times)."""
    samples = []
    for call in calls:
        call()
        for _ in range(repeats):
            start = time.perf_counter()
            call()
            samples.append(time.perf_counter() - start)
    return 1e6 * float(np.median(samples))


def joint_vertical_qp(physics, env_points, env_normals, modes, v_desired) -> QP:
    """The vertical eq. 5 as ONE QP in (v, forces), for comparison with the separated solve."""
    fingers, env = contact_pairs(FINGER_POINTS, FINGER_NORMALS), contact_pairs(env_points, env_normals)
    forces = force_model(physics.finger, physics.mu_env, fingers, env, modes)
    velocity = velocity_rows(env, [0.0] * len(env), modes)
    rows = np.array(velocity.rows).reshape(-1, 3)
    k, n_a, n_g = len(forces.weight), len(velocity.b), len(velocity.h)
    C = np.zeros((n_a + 3 + n_g + len(forces.h), 3 + k))
    C[:n_a, :3] = rows[:n_a]
    C[n_a:n_a + 3, 3:] = forces.wrench
    C[n_a + 3:n_a + 3 + n_g, :3] = rows[n_a:]
    C[n_a + 3 + n_g:, 3:] = forces.G
    return assemble([1.0, 1.0, 1.0] + [EPS * w for w in forces.weight], (-v_desired).tolist() + [0.0] * k,
                    C.reshape(-1).tolist(), velocity.b + load_wrench(physics, 0.0, None).tolist(),
                    velocity.h + forces.h, 3)


def separated_qps(physics, env_points, env_normals, modes, v_desired) -> list[QP]:
    """The force QP and the velocity QP that closest_feasible_velocity solves in the vertical plane."""
    fingers, env = contact_pairs(FINGER_POINTS, FINGER_NORMALS), contact_pairs(env_points, env_normals)
    forces = force_model(physics.finger, physics.mu_env, fingers, env, modes)
    qps = [force_qp(forces, load_wrench(physics, 0.0, None).tolist())]
    velocity = velocity_rows(env, [0.0] * len(env), modes)
    if velocity.rows:
        qps.append(velocity_qp(v_desired, velocity))
    return qps


def main() -> None:
    rng = np.random.default_rng(0)
    desired = [0.2 * d / np.linalg.norm(d) for d in rng.normal(size=(3, 3))]
    small = np.ones(5)
    calibration = median_us(lambda: np.max(small), 3000)
    print(f"median microseconds; all modes x 3 desired twists; 2 fingers (np.max of 5 numbers: {calibration:.2f} us)")
    for n_env, (points, normals) in ENV.items():
        modes = enumerate_modes(points, normals)
        print(f"\nn_env = {n_env}: {len(modes)} modes")
        for solver in BACKENDS:
            def cfv(physics, mode, v):
                return lambda: closest_feasible_velocity(physics, FINGER_POINTS, FINGER_NORMALS, points, normals,
                                                         mode, v, solver)
            vertical = pooled_median_us([cfv(VERTICAL, mode, v) for mode in modes for v in desired], 20)
            tabletop = pooled_median_us([cfv(TABLETOP, mode, v) for mode in modes for v in desired], 20)
            backend = qp.backend(solver)
            split = [problem for mode in modes for v in desired
                     for problem in separated_qps(VERTICAL, points, normals, mode, v)]
            joint = [joint_vertical_qp(VERTICAL, points, normals, mode, v) for mode in modes for v in desired]
            split_solve = pooled_median_us([lambda problem=problem: backend(problem) for problem in split], 20)
            split_checked = pooled_median_us([lambda problem=problem: qp.solve(problem, solver)
                                              for problem in split], 20)
            joint_solve = pooled_median_us([lambda problem=problem: backend(problem) for problem in joint], 20)
            joint_total = pooled_median_us(
                [lambda mode=mode, v=v: qp.solve(joint_vertical_qp(VERTICAL, points, normals, mode, v), solver)
                 for mode in modes for v in desired], 20)
            print(f"  {solver:9s} closest_feasible_velocity vertical {vertical:7.1f}  tabletop {tabletop:7.1f}"
                  f" | per separated QP: solver {split_solve:6.1f}, +check {split_checked:6.1f}"
                  f" | joint QP solver {joint_solve:6.1f}"
                  f" | joint vertical build+solve {joint_total:7.1f}")
        equilibrium = median_us(lambda: rest_residual(VERTICAL, points, normals), 300)
        print(f"  static equilibrium (LP, any backend) {equilibrium:7.1f}")


if __name__ == "__main__":
    main()
