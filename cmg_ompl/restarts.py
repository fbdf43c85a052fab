"""Restarts: fresh trees, one after another, until one solves or the termination condition fires.

A tree that makes an early wrong choice (P7's block entering the passage the wrong way round) rarely recovers, and
sampling-based planners' run times are heavy-tailed; cutting such a tree and starting afresh is the textbook remedy
(Luby, Sinclair and Zuckerman 1993; Wedge and Branicky 2008). Tree k grows to max_nodes * c_k extensions, with the
caps c_k of the schedule:

- ``luby``: 1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8, ... (Luby's universal sequence: within a log factor of the
  best fixed cap whatever the run-time distribution);
- ``fixed``: 1, 1, 1, ...

Tree k draws from random stream k of the planner's seed (stream 0 is the single tree of a run without restarts), so
runs stay deterministic. The tree kept is the one that solved, else the one whose best node is closest to the goal.
"""

from __future__ import annotations

from typing import Callable, Protocol

SCHEDULES = ("luby", "fixed")


def luby(k: int) -> int:
    """The k-th term (from 0) of Luby's sequence: 2^(i-1) if k + 1 = 2^i - 1, else luby(k + 1 - (2^(i-1)))
    with 2^(i-1) <= k + 1 < 2^i - 1."""
    n = k + 1
    while True:
        i = n.bit_length()
        if n == (1 << i) - 1:
            return 1 << (i - 1)
        n -= (1 << (i - 1)) - 1


def cap_factor(schedule: str, k: int) -> int:
    """c_k of the schedule (module docstring)."""
    if schedule == "luby":
        return luby(k)
    if schedule == "fixed":
        return 1
    raise ValueError(f"unknown restart schedule {schedule!r}; known: {', '.join(SCHEDULES)}")


class TreeSearch(Protocol):
    """What the restarts need of a search growing one tree (search.Search)."""

    solved: bool
    exhausted: bool

    def run(self, should_stop: Callable[[], bool]) -> bool: ...

    def best_goal_distance(self) -> float: ...


class Restarts:
    """Grow trees from `new_tree(k, max_extensions)` until one solves or should_stop(); `restarts=False` grows the
    first tree alone (the paper's planner). `run` may be called again to go on where it stopped."""

    def __init__(self, new_tree: Callable[[int, int], TreeSearch], max_nodes: int, schedule: str, restarts: bool):
        self.new_tree = new_tree
        self.max_nodes = max_nodes
        self.schedule = schedule
        self.restarts = restarts
        self.current: TreeSearch | None = None
        self.best: TreeSearch | None = None
        self.trees = 0

    def configure(self, max_nodes: int, schedule: str, restarts: bool) -> None:
        """Take new parameters for the trees to come (a resumed run)."""
        self.max_nodes, self.schedule, self.restarts = max_nodes, schedule, restarts

    def cap(self, k: int) -> int:
        """The extension cap of tree k: max_nodes c_k."""
        return self.max_nodes * cap_factor(self.schedule, k)

    def current_cap(self) -> int:
        """The cap of the tree growing now."""
        return self.cap(self.trees - 1)

    def _next(self) -> TreeSearch:
        tree = self.new_tree(self.trees, self.cap(self.trees))
        self.trees += 1
        return tree

    def _keep(self, tree: TreeSearch) -> None:
        if self.best is None or tree.solved or (not self.best.solved
                                                and tree.best_goal_distance() < self.best.best_goal_distance()):
            self.best = tree

    def run(self, should_stop: Callable[[], bool]) -> bool:
        """Grow trees until one solves (True), should_stop() fires, or without restarts the first is exhausted."""
        if self.current is None:
            self.current = self._next()
        while True:
            solved = self.current.run(should_stop)
            self._keep(self.current)
            if solved or not self.current.exhausted or not self.restarts or should_stop():
                return solved
            self.current = self._next()
