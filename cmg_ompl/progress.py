"""Progress of a running plan: a snapshot of the planner's search, polled from OMPL's termination condition, and the
live line `cmg-ompl plan` keeps on a terminal's stderr.

The poll only reads the search (node count, best goal distance, and a tree count where the search keeps several
trees), so a run with progress grows the same tree as one without.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, TextIO

from ompl import base as ob

if TYPE_CHECKING:
    from .planner import CMGPlanner


@dataclass(frozen=True)
class Progress:
    """One look at a running search: seconds since the solve began, the limit, the nodes of the tree being grown
    (waypoints not counted, as in the trajectory's tree_nodes), the least goal distance of its nodes (1 is the goal
    ellipse's boundary), and the trees grown so far (None: not counted)."""

    elapsed: float
    time_limit: float
    nodes: int
    best_goal_distance: float
    trees: int | None = None

    def line(self) -> str:
        """'trees 2 | tree nodes 57 | best goal distance 1.84 | 3.1 s of 60 s' (no trees part without a count)."""
        trees = "" if self.trees is None else f"trees {self.trees} | "
        return (f"{trees}tree nodes {self.nodes} | best goal distance {self.best_goal_distance:.3g} | "
                f"{self.elapsed:.1f} s of {self.time_limit:g} s")


def snapshot(planner: CMGPlanner, elapsed: float, time_limit: float) -> Progress | None:
    """The Progress of a CMGPlanner's growing tree (with restarts: the current one, and how many have grown), or
    None before its first tree exists."""
    runner = planner.runner
    if runner is None or runner.current is None:
        return None
    tree = runner.current.tree
    nodes = sum(1 for node in tree.nodes if not node.waypoint)
    return Progress(elapsed, time_limit, nodes, float(tree.goal_distances().min()), runner.trees)


def termination(planner: CMGPlanner, time_limit: float, report: Callable[[Progress], None],
                interval: float = 0.1) -> ob.PlannerTerminationCondition:
    """OMPL's timed termination condition for time_limit, or-ed with a poll that passes report a snapshot of the
    planner at most every interval seconds; the poll never stops the planner."""
    started = time.perf_counter()
    last = [started - interval]

    def poll() -> bool:
        now = time.perf_counter()
        if now - last[0] >= interval:
            last[0] = now
            progress = snapshot(planner, now - started, time_limit)
            if progress is not None:
                report(progress)
        return False

    return ob.plannerOrTerminationCondition(ob.timedPlannerTerminationCondition(time_limit),
                                            ob.PlannerTerminationCondition(poll))


class ProgressLine:
    """Keeps one line on stream (a terminal) rewritten with each Progress, once a run has lasted `delay` seconds;
    `clear()` removes it."""

    def __init__(self, stream: TextIO, delay: float = 1.0) -> None:
        self.stream = stream
        self.delay = delay
        self.shown = False

    def __call__(self, progress: Progress) -> None:
        """Show progress, once it is `delay` seconds into the run."""
        if progress.elapsed < self.delay:
            return
        self.stream.write(f"\r\x1b[K{progress.line()}")
        self.stream.flush()
        self.shown = True

    def clear(self) -> None:
        """Erase the line, if one was written."""
        if self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = False
