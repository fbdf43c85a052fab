"""Restarts: Luby's sequence, the schedule of node caps and stall limits, stalled trees, which tree is kept."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from cmg_ompl import load_problem, verify
from cmg_ompl.api import plan
from cmg_ompl.restarts import Budget, Restarts, cap_factor, luby
from cmg_ompl.search import Search
from cmg_ompl.settings import Settings
from conftest import REPO, timeless


@pytest.fixture(scope="module")
def star_roll():
    return load_problem(REPO / "examples" / "star_roll.toml")


def test_luby_sequence():
    assert [luby(k) for k in range(15)] == [1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8]
    assert luby(30) == 16


def test_schedules():
    assert [cap_factor("fixed", k) for k in range(4)] == [1, 1, 1, 1]
    with pytest.raises(ValueError, match="unknown restart schedule"):
        cap_factor("geometric", 0)


@dataclass
class FakeTree:
    """Solves when grown to `needs` extensions within its node cap; its best goal distance is `distance`."""

    needs: int
    budget: Budget
    distance: float
    solved: bool = False
    exhausted: bool = False

    def run(self, should_stop) -> bool:
        self.solved = self.needs <= self.budget.nodes
        self.exhausted = not self.solved
        return self.solved

    def best_goal_distance(self) -> float:
        return 0.0 if self.solved else self.distance


def make(needs: list[int], distances: list[float], made: list):
    def new_tree(k: int, budget: Budget) -> FakeTree:
        made.append((k, budget.nodes))
        return FakeTree(needs[k], budget, distances[k])
    return new_tree


def schedule(max_nodes: int, name: str, restarts: bool, stall_attempts: int | None = 500) -> Settings:
    return Settings(max_nodes=max_nodes, restart_schedule=name, restarts=restarts, stall_attempts=stall_attempts)


def test_restarts_follow_the_luby_caps_until_a_tree_solves():
    made = []
    restarts = Restarts(make([999, 999, 350, 1], [3.0, 2.0, 5.0, 1.0], made), schedule(200, "luby", True))
    assert restarts.run(lambda: False)
    assert made == [(0, 200), (1, 200), (2, 400)]
    assert restarts.trees == 3 and restarts.best.budget.nodes == 400


def test_without_restarts_the_first_tree_is_all():
    made = []
    restarts = Restarts(make([999, 1], [3.0, 1.0], made), schedule(200, "luby", False))
    assert not restarts.run(lambda: False)
    assert made == [(0, 200)] and restarts.trees == 1


def test_unsolved_the_tree_closest_to_the_goal_is_kept():
    made = []
    restarts = Restarts(make([999] * 3, [3.0, 1.5, 2.0], made), schedule(100, "fixed", True))
    assert not restarts.run(lambda: len(made) >= 3)
    assert restarts.trees == 3 and restarts.best.distance == 1.5


def test_node_caps_and_stall_limits_follow_the_schedule_in_their_own_units():
    restarts = Restarts(make([], [], []), schedule(200, "luby", True, stall_attempts=50))
    assert [restarts.budget(k) for k in range(4)] == [Budget(200, 50), Budget(200, 50), Budget(400, 100),
                                                      Budget(200, 50)]
    restarts.configure(schedule(200, "luby", False, stall_attempts=50))
    assert restarts.budget(2) == Budget(400, None)  # the paper's single tree: only its node cap ends it
    restarts.configure(schedule(200, "fixed", True, stall_attempts=None))
    assert restarts.budget(2) == Budget(200, None)


def test_a_tree_that_adds_no_node_for_stall_attempts_in_a_row_is_exhausted(star_roll):
    tree = Search(star_roll, Settings(seed=1, stall_attempts=30))
    assert not tree.run()
    assert tree.exhausted and tree.failed_attempts == 30 and tree.extensions < tree.settings.max_nodes
    unlimited = Search(star_roll, Settings(seed=1, stall_attempts=None, max_nodes=tree.extensions + 1))
    unlimited.run()
    assert unlimited.extensions == tree.extensions + 1  # without a stall limit only the node cap ends it


def test_a_stalled_tree_is_followed_by_a_fresh_one(star_roll):
    grown = []

    def new_tree(k: int, budget: Budget) -> Search:
        grown.append(Search(star_roll, budget.applied(Settings(seed=1)), stream=k))
        return grown[-1]

    restarts = Restarts(new_tree, Settings(seed=1, stall_attempts=30))
    assert not restarts.run(lambda: len(grown) > 1)
    assert restarts.trees == 2 and grown[0].failed_attempts == 30
    assert grown[0].extensions < grown[0].settings.max_nodes  # the stall ended it, not the node cap


def test_a_tree_that_exhausts_its_cap_is_followed_by_fresh_ones_until_one_solves(p3):
    first = plan(p3, seed=0, time_limit=60.0, max_nodes=1)
    assert first.trajectory.solved and first.trajectory.trees > 1
    assert verify(p3, first.trajectory).complete
    again = plan(p3, seed=0, time_limit=60.0, max_nodes=1)
    assert timeless(first.trajectory.to_json()) == timeless(again.trajectory.to_json())
    # tree_nodes and the tree arrays describe the tree that produced the path
    assert first.trajectory.tree_nodes <= len(first.poses) and first.path_indices[-1] < len(first.poses)


def test_a_first_tree_that_solves_is_the_single_tree(p1):
    with_restarts = plan(p1, seed=0, time_limit=60.0)
    assert with_restarts.trajectory.trees == 1
    single = plan(p1, seed=0, time_limit=60.0, restarts=False)
    assert timeless(with_restarts.trajectory.to_json()) == timeless(single.trajectory.to_json())


def test_the_next_tree_draws_from_the_next_stream_of_the_same_seed(p3):
    trees = [Search(p3, Settings(seed=4, max_nodes=3), stream=k) for k in (0, 1)]
    for tree in trees:
        tree.run()
    poses = [[tuple(n.q) for n in tree.tree.nodes] for tree in trees]
    assert poses[0] != poses[1]
    single = Search(p3, Settings(seed=4, max_nodes=3))
    single.run()
    assert [tuple(n.q) for n in single.tree.nodes] == poses[0]


def test_the_box_corner_example_stays_solved():
    # a user's tabletop task nobody tuned for: one 200-node tree rarely solves it, the defaults do
    problem = load_problem(REPO / "examples" / "box_corner.toml")
    trajectory = plan(problem, seed=0, time_limit=60.0).trajectory
    assert verify(problem, trajectory).complete, verify(problem, trajectory).summary()
