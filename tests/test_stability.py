"""The stability margin (stability.stability_margin, margin_reaches) and its use by the search and the files.

The margin is the half-side rho of the largest cube of disturbances (world-axis forces up to rho * weight, moment up
to rho * weight * length) the contacts can add to their load in the same mode. Closed forms below: a block resting on
two floor corners at (+-1/2, -1/2) with friction mu has rho = min(mu / (1 + mu), 1 / (2 (1 + length))): at the cube's
corner that pulls up by rho weights, friction must carry rho of the remaining (1 - rho) weight, and the normal forces
must make the moment rho length plus the friction's rho / 2 within the same (1 - rho).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cmg_ompl.cli import main
from cmg_ompl.contact_models import PointFinger
from cmg_ompl.contacts import LocalContacts
from cmg_ompl.export import motion_margins, search_trajectory
from cmg_ompl.extender import node_modes
from cmg_ompl.mechanics import Physics
from cmg_ompl.planes import TABLETOP, VERTICAL
from cmg_ompl.search import Search
from cmg_ompl.settings import Settings
from cmg_ompl.stability import margin_reaches, stability_margin
from cmg_ompl.trajectory import Trajectory, TrajectoryError
from conftest import problem_file

P1 = problem_file("p1")
LENGTH = 0.4
NO_CONTACTS = LocalContacts([], [])
REST = np.zeros(3)
FLOOR = LocalContacts([((-0.5, -0.5), (0.0, 1.0)), ((0.5, -0.5), (0.0, 1.0))], [0.0, 0.0])
SIDES = [(1.0, 0.0), (-1.0, 0.0)]


def vertical(mu_env: float = 0.3, mu_finger: float = 0.8, finger_fn_max: float = 10.0) -> Physics:
    return Physics(VERTICAL, 10.0, mu_env, PointFinger(mu_finger, finger_fn_max), 0.0, 0.0)


def resting_margin(physics: Physics, theta: float) -> float | None:
    """The block standing on its two bottom corners, both sticking, no fingers (theta tilts the floor)."""
    return stability_margin(physics, theta, [], FLOOR, ("fixed", "fixed"), REST, length=LENGTH)


def pinch_margin(physics: Physics, height: float) -> float | None:
    """A unit block in the air, pinched by two fingers on its left and right faces at the given height."""
    fingers = list(zip([(-0.5, height), (0.5, height)], SIDES))
    return stability_margin(physics, 0.0, fingers, NO_CONTACTS, (), REST, length=LENGTH)


# -- the margin ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mu", [0.3, 0.8])
def test_resting_block_margin_matches_the_closed_form(mu):
    expected = min(mu / (1.0 + mu), 1.0 / (2.0 * (1.0 + LENGTH)))
    assert resting_margin(vertical(mu_env=mu), 0.0) == pytest.approx(expected, rel=1e-6)


def test_pinch_at_the_middle_beats_a_pinch_near_the_edge():
    physics = vertical()
    margins = [pinch_margin(physics, height) for height in (0.0, 0.2, 0.45)]
    assert margins[0] > margins[1] > margins[2] > 0.0


def test_motion_needing_the_whole_friction_cone_has_zero_margin():
    physics = vertical()
    friction_angle = math.atan(physics.mu_env)
    tilted = [resting_margin(physics, fraction * friction_angle) for fraction in (0.5, 0.9, 0.99)]
    assert tilted[0] > tilted[1] > tilted[2] > 0.0
    assert resting_margin(physics, friction_angle) == pytest.approx(0.0, abs=1e-6)
    # two fingers whose friction at their force limit carries exactly the weight: 2 * 0.5 * 10 = 10
    assert pinch_margin(vertical(mu_finger=0.5), 0.0) == pytest.approx(0.0, abs=1e-6)


def test_sliding_gives_up_the_friction_cone():
    """A finger on top presses the block onto the floor: sticking, the floor's cones resist any sideways push the
    extra load allows; sliding, the floor's friction is stuck on one edge of its cone and only the finger adapts."""
    physics = vertical()

    def pressed(modes: tuple[str, str]) -> float | None:
        return stability_margin(physics, 0.0, [((0.0, 0.5), (0.0, -1.0))], FLOOR, modes, np.array([0.1, 0.0, 0.0]),
                                length=LENGTH)

    assert pressed(("fixed", "fixed")) > 2.0 * resting_margin(physics, 0.0)
    assert 0.0 < pressed(("right", "right")) < 0.2 * pressed(("fixed", "fixed"))


def test_caged_object_has_unbounded_margin_and_an_unbalanced_one_none():
    corners = [[-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]]
    points = [corners[i] for i in (0, 1, 2, 3, 0, 2, 1, 3)]            # floor, ceiling, left wall, right wall
    normals = [[0.0, 1.0]] * 2 + [[0.0, -1.0]] * 2 + [[1.0, 0.0]] * 2 + [[-1.0, 0.0]] * 2
    walls = LocalContacts(list(zip(points, normals)), [0.0] * 8)
    assert stability_margin(vertical(), 0.0, [], walls, ("fixed",) * 8, REST, length=LENGTH) == math.inf
    assert stability_margin(vertical(), 0.0, [], NO_CONTACTS, (), REST, length=LENGTH) is None


def test_tabletop_push_uses_capacity_that_rest_leaves_free():
    physics = Physics(TABLETOP, 10.0, 0.3, PointFinger(0.8, 10.0), 5.0, 5.0 * 0.38)
    fingers = list(zip([(-0.5, 0.0), (0.5, 0.0)], SIDES))
    at_rest = stability_margin(physics, 0.0, fingers, NO_CONTACTS, (), REST, length=LENGTH)
    pushed = stability_margin(physics, 0.0, fingers, NO_CONTACTS, (), np.array([0.0, 0.1, 0.0]), length=LENGTH)
    assert at_rest > pushed > 0.0


@pytest.mark.parametrize("height", [0.0, 0.3])
def test_margin_reaches_agrees_with_the_lp(height):
    physics = vertical()
    margin = pinch_margin(physics, height)
    fingers = list(zip([(-0.5, height), (0.5, height)], SIDES))

    def reaches(radius: float) -> bool:
        return margin_reaches(physics, 0.0, fingers, NO_CONTACTS, (), REST, radius, length=LENGTH)

    assert reaches(0.0) and reaches(margin * (1.0 - 1e-6))
    assert not reaches(margin * (1.0 + 1e-3))


# -- the search: filter and relocation ranking -----------------------------------------------------------------


def tree_margins(search: Search) -> list[float]:
    return [m for i in range(1, len(search.tree.nodes)) for m in motion_margins(search.extender, search.tree.nodes[i])]


def test_filter_never_admits_a_motion_below_the_threshold(p1):
    threshold = 0.15
    unfiltered = Search(p1, Settings(seed=0, max_nodes=30))
    unfiltered.run()
    assert min(tree_margins(unfiltered)) < threshold      # the filter has something to reject

    search = Search(p1, Settings(seed=0, max_nodes=30, stability_margin_min=threshold))
    search.run()
    assert len(search.tree.nodes) > 1
    assert min(tree_margins(search)) >= threshold - 1e-7


def test_more_relocation_candidates_never_pick_a_less_stable_grasp(p1):
    """P1 starts without fingers, so the first extension relocates; with the same seed, the first candidate of
    relocation_candidates = 6 is the one relocation_candidates = 1 takes."""
    def relocation(seed: int, candidates: int) -> tuple[tuple[str, ...], float]:
        search = Search(p1, Settings(seed=seed, relocation_candidates=candidates))
        start = search.tree.nodes[0]
        targets = (np.asarray(p1.goal, dtype=float),)
        for mode in node_modes(start):
            change = search.extender.change_fingers(start, mode, targets)
            if change is not None:
                fingers, _, _, first = change
                return mode, search.extender.step_margin(start.q, fingers, start.contacts, mode, first.v)
        raise AssertionError("no relocation found")

    gains = []
    for seed in range(6):
        first_mode, first = relocation(seed, 1)
        best_mode, best = relocation(seed, 6)
        assert best_mode == first_mode
        gains.append(best - first)
    assert min(gains) >= 0.0
    assert max(gains) > 0.05


# -- the trajectory and the command line -----------------------------------------------------------------------


def test_trajectory_carries_margins_only_when_asked(p1):
    plain = Search(p1, Settings(seed=1))
    plain.run()
    assert "min_stability_margin" not in search_trajectory(plain).stats()
    assert all("margin" not in step for step in search_trajectory(plain).to_dict()["steps"])

    search = Search(p1, Settings(seed=1, stability_margin_min=0.0))
    assert search.run()
    trajectory = search_trajectory(search)
    margins = [s.margin for s in trajectory.steps if s.margin is not None]
    assert len(margins) == sum(len(search.tree.nodes[i].segment.solutions) for i in search.tree.path_indices()[1:])
    assert trajectory.stats()["min_stability_margin"] == pytest.approx(min(margins))

    loaded = Trajectory.from_json(trajectory.to_json())
    assert [s.margin for s in loaded.steps] == pytest.approx([s.margin for s in trajectory.steps])
    assert loaded.stats() == trajectory.stats()


def test_unbounded_margin_is_null_in_the_file_and_bad_margins_are_refused(p1):
    search = Search(p1, Settings(seed=1, stability_margin_min=0.0))
    search.run()
    data = search_trajectory(search).to_dict()
    data["steps"][0]["margin"] = None
    loaded = Trajectory.from_json(json.dumps(data))
    assert loaded.steps[0].margin == math.inf
    assert json.loads(loaded.to_json())["steps"][0]["margin"] is None

    data["steps"][0]["margin"] = -0.5
    with pytest.raises(TrajectoryError, match=r"steps\[0\]\.margin"):
        Trajectory.from_json(json.dumps(data))


def test_cli_plans_with_the_filter(tmp_path, capsys):
    out = tmp_path / "p1.json"
    assert main(["plan", str(P1), "--stability-margin-min", "0.1", "--relocation-candidates", "3",
                 "--out", str(out)]) == 0
    assert "min stability margin" in capsys.readouterr().out
    assert json.loads(out.read_text())["stats"]["min_stability_margin"] >= 0.1 - 1e-7


@pytest.mark.parametrize("value", ["-0.1", "inf", "x"])
def test_cli_refuses_a_bad_margin(capsys, value):
    assert main(["plan", str(P1), "--stability-margin-min", value]) == 2
    assert "--stability-margin-min" in capsys.readouterr().err


@pytest.mark.parametrize("params", [{"stability_margin_min": -0.1}, {"stability_margin_min": math.inf},
                                    {"relocation_candidates": 0}])
def test_out_of_range_margin_parameters_raise(params):
    with pytest.raises(ValueError, match=next(iter(params))):
        Settings(**params).validated()
