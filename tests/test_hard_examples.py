"""The hard examples stay solved with the defaults: the puck maze, a goal-greedy trap that a tree aiming along the grid
geodesic gets out of, and the star rolled along the floor, whose trees stall and restart. The seeds are ones whose
first trees solve within a second or two of CPU, so each test stays well under the time limit."""

import pytest

from cmg_ompl import load_problem, verify
from cmg_ompl.api import plan
from conftest import REPO


@pytest.mark.parametrize("name, seed", [("puck_maze", 3), ("puck_maze", 8), ("star_roll", 4), ("star_roll", 8)])
def test_the_hard_example_stays_solved_with_the_defaults(name, seed):
    problem = load_problem(REPO / "examples" / f"{name}.toml")
    trajectory = plan(problem, seed=seed, time_limit=12.0).trajectory
    report = verify(problem, trajectory)
    assert trajectory.solved and report.complete, report.summary()
