"""Restarts: Luby's sequence, the schedule of caps, which tree is kept."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from cmg_ompl.restarts import Restarts, cap_factor, luby


def test_luby_sequence():
    assert [luby(k) for k in range(15)] == [1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8]
    assert luby(30) == 16


def test_schedules():
    assert [cap_factor("fixed", k) for k in range(4)] == [1, 1, 1, 1]
    with pytest.raises(ValueError, match="unknown restart schedule"):
        cap_factor("geometric", 0)


@dataclass
class FakeTree:
    """Solves when grown to `needs` extensions within its cap; its best goal distance is `distance`."""

    needs: int
    cap: int
    distance: float
    solved: bool = False
    exhausted: bool = False

    def run(self, should_stop) -> bool:
        self.solved = self.needs <= self.cap
        self.exhausted = not self.solved
        return self.solved

    def best_goal_distance(self) -> float:
        return 0.0 if self.solved else self.distance


def make(needs: list[int], distances: list[float], made: list):
    def new_tree(k: int, cap: int) -> FakeTree:
        made.append((k, cap))
        return FakeTree(needs[k], cap, distances[k])
    return new_tree


def test_restarts_follow_the_luby_caps_until_a_tree_solves():
    made = []
    restarts = Restarts(make([999, 999, 350, 1], [3.0, 2.0, 5.0, 1.0], made), 200, "luby", True)
    assert restarts.run(lambda: False)
    assert made == [(0, 200), (1, 200), (2, 400)]
    assert restarts.trees == 3 and restarts.best.cap == 400


def test_without_restarts_the_first_tree_is_all():
    made = []
    restarts = Restarts(make([999, 1], [3.0, 1.0], made), 200, "luby", False)
    assert not restarts.run(lambda: False)
    assert made == [(0, 200)] and restarts.trees == 1


def test_unsolved_the_tree_closest_to_the_goal_is_kept():
    made = []
    restarts = Restarts(make([999] * 3, [3.0, 1.5, 2.0], made), 100, "fixed", True)
    assert not restarts.run(lambda: len(made) >= 3)
    assert restarts.trees == 3 and restarts.best.distance == 1.5
