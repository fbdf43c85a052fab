"""Plans carry the step length h their verification depends on."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

import cmg_ompl
from cmg_ompl.settings import Settings
from cmg_ompl.trajectory import Trajectory, TrajectoryError
from cmg_ompl.verifier import STEP_SLACK, max_step

P1 = Path(__file__).resolve().parent.parent / "problems" / "p1_move_pivot.toml"


@pytest.mark.parametrize("h", [0.5, 1.0])
def test_plans_with_a_long_step_verify(h):
    problem = cmg_ompl.load_problem(P1)
    result = cmg_ompl.plan(problem, seed=0, time_limit=20, h=h)
    assert result.trajectory.solved
    again = Trajectory.from_json(result.trajectory.to_json())
    assert again.step_length == h
    assert cmg_ompl.verify(problem, again).valid
    # The same plan read as if made with the default h has steps too long for it.
    assert not cmg_ompl.verify(problem, replace(again, step_length=None)).valid


def test_a_file_without_a_step_length_means_the_default():
    assert max_step(replace(_tiny(), step_length=None)) == pytest.approx(Settings().h + STEP_SLACK)
    assert max_step(replace(_tiny(), step_length=0.5)) == pytest.approx(0.5 + STEP_SLACK)


def test_a_bad_step_length_is_refused():
    data = _tiny().to_dict()
    data["step_length"] = -1
    with pytest.raises(TrajectoryError, match="bad.json: step_length: expected a number > 0"):
        Trajectory.from_json(json.dumps(data), "bad.json")


def _tiny() -> Trajectory:
    problem = cmg_ompl.load_problem(P1)
    return cmg_ompl.plan(problem, seed=0, time_limit=5, simplify=False).trajectory
