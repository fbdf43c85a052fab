"""closest_feasible_velocity and static equilibrium against stored outputs, on many random cases and every backend.

tests/data/mechanics_reference.json.gz holds seeded random inputs (contacts, modes from enumerate_modes, distances,
desired twists, both planes, with and without finger force limits) and what the mechanics gave for them when it
was recorded (commit 04894d8, before the QP assembly was made faster). Its static-equilibrium verdicts came from a
least-force QP; the product decides equilibrium by the LP (equilibrium.held), which must give the same verdicts. A
change to the mechanics that should not change its results must keep matching them. To record again (only for an
intended change of results):
python -m tests.test_mechanics_reference
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cmg_ompl.contact_models import PointFinger
from cmg_ompl.contacts import LocalContacts
from cmg_ompl.equilibrium import balance_residual, load_wrench, slack
from cmg_ompl.mechanics import Physics, feasibility_depends_on_twist
from cmg_ompl.mechanics import closest_feasible_velocity as local_closest_feasible_velocity
from cmg_ompl.modes import Mode, enumerate_modes
from cmg_ompl.planes import PLANES, TABLETOP

BACKENDS = ("proxqp", "daqp", "quadprog")
REFERENCE = Path(__file__).parent / "data" / "mechanics_reference.json.gz"
V_TOLERANCE, FORCE_TOLERANCE = 1e-7, 1e-6


def _unit(angle: float) -> list[float]:
    return [math.cos(angle), math.sin(angle)]


def _contact_set(rng: np.random.Generator) -> tuple[list, list, list, list]:
    """Finger and environment (points, normals): the corners of a box on a floor and against walls, or random."""
    n_fingers = int(rng.integers(0, 3))
    finger_points = rng.uniform(-0.5, 0.5, size=(n_fingers, 2)).tolist()
    finger_normals = [_unit(math.atan2(-y, -x) + rng.normal(scale=0.5)) for x, y in finger_points]
    if rng.random() < 0.5:
        w, h = rng.uniform(0.2, 0.6, size=2)
        corners = [[-w, -h], [w, -h], [-w, h], [w, h]]
        candidates = [(corners[0], [0.0, 1.0]), (corners[1], [0.0, 1.0]), (corners[0], [1.0, 0.0]),
                      (corners[2], [1.0, 0.0]), (corners[1], [-1.0, 0.0]), (corners[3], [-1.0, 0.0])]
        chosen = rng.choice(len(candidates), size=int(rng.integers(1, 5)), replace=False)
        env_points, env_normals = [candidates[i][0] for i in chosen], [candidates[i][1] for i in chosen]
    else:
        n_env = int(rng.integers(0, 4))
        env_points = rng.uniform(-0.5, 0.5, size=(n_env, 2)).tolist()
        env_normals = [_unit(angle) for angle in rng.uniform(0.0, 2.0 * math.pi, size=n_env)]
    return finger_points, finger_normals, env_points, env_normals


def _physics(rng: np.random.Generator, plane: str) -> dict:
    f_max = math.inf if rng.random() < 0.4 else float(rng.uniform(0.5, 10.0))
    ls_force = 0.0 if plane == "vertical" or rng.random() < 0.1 else 10.0 * float(rng.uniform(0.1, 0.6))
    return dict(plane=plane, weight=10.0, mu_env=float(rng.uniform(0.0, 0.8)), mu_finger=float(rng.uniform(0.0, 1.0)),
                finger_fn_max=f_max, ls_force=ls_force, ls_moment=ls_force * float(rng.uniform(0.1, 0.5)))


def reference_cases(count: int = 1200, seed: int = 2024) -> list[dict]:
    """Seeded random inputs; each case is a contact set in up to 3 of its modes."""
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        finger_points, finger_normals, env_points, env_normals = _contact_set(rng)
        modes = enumerate_modes(np.array(env_points).reshape(-1, 2), np.array(env_normals).reshape(-1, 2))
        for i in rng.choice(len(modes), size=min(3, len(modes)), replace=False):
            plane = "vertical" if rng.random() < 0.5 else "tabletop"
            touching = rng.random() < 0.6
            distances = [0.0] * len(env_points) if touching else rng.uniform(-0.01, 0.01, len(env_points)).tolist()
            cases.append(dict(physics=_physics(rng, plane), theta=float(rng.uniform(-math.pi, math.pi)),
                              finger_points=finger_points, finger_normals=finger_normals, env_points=env_points,
                              env_normals=env_normals, env_distances=distances, modes=list(modes[i]),
                              v_desired=(rng.normal(size=3) * 0.2).tolist()))
    return cases


def _physics_of(values: dict) -> Physics:
    """The Physics of a recorded case (plane by name, the finger's mu and limit as a PointFinger)."""
    return Physics(PLANES[values["plane"]], values["weight"], values["mu_env"],
                   PointFinger(values["mu_finger"], values["finger_fn_max"]), values["ls_force"], values["ls_moment"])


def _arrays(case: dict) -> tuple:
    """Physics and the positional arguments (theta, finger points and normals, env points and normals)."""
    return (_physics_of(case["physics"]), case["theta"], np.array(case["finger_points"]).reshape(-1, 2),
            np.array(case["finger_normals"]).reshape(-1, 2), np.array(case["env_points"]).reshape(-1, 2),
            np.array(case["env_normals"]).reshape(-1, 2))


def _pairs(points: np.ndarray, normals: np.ndarray) -> list:
    return list(zip(points.tolist(), normals.tolist()))


def closest_feasible_velocity(physics, theta, finger_points, finger_normals, env_points, env_normals, distances,
                              modes, v_desired, solver):
    """mechanics.closest_feasible_velocity with the contacts as arrays."""
    env = LocalContacts(_pairs(env_points, env_normals), np.asarray(distances, dtype=float).tolist())
    return local_closest_feasible_velocity(physics, theta, _pairs(finger_points, finger_normals), env, modes,
                                           v_desired, solver)


def holds(physics, theta, finger_points, finger_normals, env_points, env_normals) -> bool:
    """The static-equilibrium verdict at rest, env contacts sticking (the LP, as equilibrium.held decides)."""
    residual = balance_residual(physics, finger_points, finger_normals, env_points, env_normals,
                                (Mode.FIXED,) * len(env_points), load_wrench(physics, theta, None))
    return residual <= slack(physics)


def outputs(case: dict, solver: str) -> dict:
    """closest_feasible_velocity (feasible, v, forces) and the static-equilibrium verdict for one case and backend."""
    physics, *contacts = _arrays(case)
    result = closest_feasible_velocity(physics, *contacts, np.array(case["env_distances"]), tuple(case["modes"]),
                                       np.array(case["v_desired"]), solver=solver)
    recorded = dict(feasible=result.feasible, equilibrium=holds(physics, *contacts))
    if result.feasible:
        recorded.update(v=result.v.tolist(), finger_forces=result.finger_forces.tolist(),
                        env_forces=result.env_forces.tolist())
    return recorded


def _load() -> list[dict]:
    with gzip.open(REFERENCE, "rt") as file:
        return json.load(file)


@pytest.mark.parametrize("solver", BACKENDS)
def test_results_match_the_recorded_ones(solver):
    records = _load()
    assert len(records) >= 1200
    for record in records:
        case, expected = record["case"], record["outputs"][solver]
        result = outputs(case, solver)
        assert result["feasible"] == expected["feasible"], case
        assert result["equilibrium"] == expected["equilibrium"], case
        if expected["feasible"]:
            np.testing.assert_allclose(result["v"], expected["v"], rtol=0.0, atol=V_TOLERANCE)
            for key in ("finger_forces", "env_forces"):
                np.testing.assert_allclose(np.reshape(result[key], (-1, 2)), np.reshape(expected[key], (-1, 2)),
                                           rtol=0.0, atol=FORCE_TOLERANCE)


def test_the_recorded_cases_cover_both_outcomes_in_both_planes():
    seen = {(r["case"]["physics"]["plane"], r["outputs"]["daqp"]["feasible"]) for r in _load()}
    assert seen == {("vertical", True), ("vertical", False), ("tabletop", True), ("tabletop", False)}


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_vertical_feasibility_does_not_depend_on_the_desired_twist(solver):
    """feasibility_depends_on_twist is False in the vertical plane for daqp and quadprog: every vertical case gives
    one verdict for its own v_d and for five other desired twists (the planner stops trying targets after one
    infeasible answer). ProxQP's verdicts can depend on v_d, so for it (and any other backend) it is True."""
    rng = np.random.default_rng(7)
    checked = {True: 0, False: 0}
    for case in reference_cases(count=300, seed=99):
        if case["physics"]["plane"] != "vertical":
            continue
        physics, *contacts = _arrays(case)
        assert not feasibility_depends_on_twist(physics, solver)
        assert feasibility_depends_on_twist(physics, "proxqp")
        verdicts = {closest_feasible_velocity(physics, *contacts, np.array(case["env_distances"]),
                                              tuple(case["modes"]), v_desired, solver=solver).feasible
                    for v_desired in [np.array(case["v_desired"]), *(rng.normal(size=(5, 3)) * 0.5)]}
        assert len(verdicts) == 1, case
        checked[verdicts.pop()] += 1
    assert min(checked.values()) > 20
    assert feasibility_depends_on_twist(Physics(TABLETOP, 10.0, 0.3, PointFinger(0.8, math.inf), 5.0, 3.0), solver)


def main() -> None:
    records = [dict(case=case, outputs={solver: outputs(case, solver) for solver in BACKENDS})
               for case in reference_cases()]
    REFERENCE.parent.mkdir(exist_ok=True)
    with gzip.open(REFERENCE, "wt") as file:
        json.dump(records, file)


if __name__ == "__main__":
    main()
