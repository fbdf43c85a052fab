"""Restarts: fresh trees, one after another, until one solves or the termination condition fires.

A tree that makes an early wrong choice (P7's block entering the passage the wrong way round) rarely recovers, and
sampling-based planners' run times are heavy-tailed; cutting such a tree and starting afresh is the textbook remedy
(Luby, Sinclair and Zuckerman 1993; Wedge and Branicky 2008). A tree ends when it stops growing: at max_nodes * c_k
extensions (its node cap), or after stall_attempts * c_k EXTEND attempts in a row that added no node (it stalled),
with the factors c_k of the schedule:

- ``luby``: 1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8, ... (Luby's universal sequence: within a log factor of the
  best fixed cap whatever the run-time distribution);
- ``fixed``: 1, 1, 1, ...

The trees alternate between two ways of aiming at the goal, a portfolio as SAT solvers vary their heuristics across
restarts: straight at the goal (the paper's planner), or along the grid geodesic around the obstacles
(geodesic.Geodesic). The geodesic leads out of the dead ends that aiming straight walks into (a serpentine), but
gives up the pushes against an obstacle that aiming through it gets (P4's block slid up the cliff face). The first
tree aims along the geodesic when the way round from the start is at least DETOUR times the straight line, else
straight; the next trees alternate. Tree k draws from random stream k of the planner's seed (stream 0 is the
single tree of a run without restarts), so runs stay deterministic. The tree kept is the one that solved, else the
one whose best node is closest to the goal.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol

SCHEDULES = ("luby", "fixed")


@dataclass(frozen=True)
class Budget:
    """What ends one tree: `nodes` extensions, or `stall` EXTEND attempts in a row without a new node (None: no
    stall limit)."""

    nodes: int
    stall: int | None

    def applied(self, settings: Any) -> Any:
        """The settings (settings.Settings) with this budget as their max_nodes and stall_attempts."""
        return replace(settings, max_nodes=self.nodes, stall_attempts=self.stall)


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


DETOUR = 2.0
"""Where the grid geodesic from the start is at least this many times the straight distance to the goal, the goal
lies behind a real detour and the first tree aims along the geodesic; with a shorter way round (P3, P4, P5, P7 and
box_corner: 1.02-1.49) aiming straight slides the object along the obstacles in the way."""


def by_geodesic(k: int, detour: float) -> bool:
    """Whether tree k aims along the grid geodesic rather than straight at the goal, the start's detour being
    `detour` (geodesic.Geodesic.ratios): the first tree by the detour, the next ones alternating."""
    return (k + (detour >= DETOUR)) % 2 == 1


class TreeSearch(Protocol):
    """What the restarts need of a search growing one tree (search.Search)."""

    solved: bool
    exhausted: bool

    def run(self, should_stop: Callable[[], bool]) -> bool: ...

    def best_goal_distance(self) -> float: ...


class Restarts:
    """Grow trees from `new_tree(k, budget)` until one solves or should_stop(); `restarts=False` grows the first
    tree alone (the paper's planner: only its node cap ends it, never a stall). `run` may be called again to go on
    where it stopped. `settings` (settings.Settings) gives max_nodes, stall_attempts, restart_schedule, restarts."""

    def __init__(self, new_tree: Callable[[int, Budget], TreeSearch], settings: Any):
        self.new_tree = new_tree
        self.configure(settings)
        self.current: TreeSearch | None = None
        self.best: TreeSearch | None = None
        self.trees = 0

    def configure(self, settings: Any) -> None:
        """Take new parameters for the trees to come (a resumed run)."""
        self.max_nodes, self.stall_attempts = settings.max_nodes, settings.stall_attempts
        self.schedule, self.restarts = settings.restart_schedule, settings.restarts

    def budget(self, k: int) -> Budget:
        """What ends tree k: max_nodes c_k extensions, or (with restarts) stall_attempts c_k failed attempts in a
        row."""
        c = cap_factor(self.schedule, k)
        stall = None if not self.restarts or self.stall_attempts is None else self.stall_attempts * c
        return Budget(self.max_nodes * c, stall)

    def current_budget(self) -> Budget:
        """The budget of the tree growing now."""
        return self.budget(self.trees - 1)

    def _next(self) -> TreeSearch:
        tree = self.new_tree(self.trees, self.budget(self.trees))
        self.trees += 1
        return tree

    def _keep(self, tree: TreeSearch) -> None:
        if self.best is None or tree.solved or (not self.best.solved
                                                and tree.best_goal_distance() < self.best.best_goal_distance()):
            self.best = tree

    def run(self, should_stop: Callable[[], bool]) -> bool:
        """Grow trees until one solves (True), should_stop() fires, or without restarts the first is exhausted (its
        node cap reached)."""
        if self.current is None:
            self.current = self._next()
        while True:
            solved = self.current.run(should_stop)
            self._keep(self.current)
            if solved or not self.current.exhausted or not self.restarts or should_stop():
                return solved
            self.current = self._next()
