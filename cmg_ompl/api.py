"""One call from a task to a plan: `plan(problem) -> PlanResult`, through OMPL's SimpleSetup."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from ompl import util as ou

from .planner import CMGPlanner, CMGRandomTree
from .problem import Problem
from .progress import Progress, termination
from .settings import Settings
from .setup import make_setup
from .trajectory import Trajectory

MAX_TIME_LIMIT = 1e6
"""Seconds; OMPL's timed termination condition overflows near 9.2e9 s and then stops the planner at once."""

PLANNERS = {"rrt": CMGPlanner, "random-tree": CMGRandomTree}
"""The planners by name: Algorithm 1 (the contact-mode guided RRT) and Algorithm 2 (the random tree)."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The trajectory, OMPL's status string, the explored tree, and for an unsolved run the limit that stopped it."""

    trajectory: Trajectory
    status: str
    poses: np.ndarray          # (N, 3) tree node poses
    parents: np.ndarray        # (N,) parent index, -1 for the root
    path_indices: tuple[int, ...]
    settings: dict[str, Any]
    stopped_by: str | None = None  # unsolved: "max_nodes" (the node cap, without restarts) or "time_limit"


def plan(problem: Problem, *, seed: int = Settings.seed, time_limit: float = 60.0, max_nodes: int | None = None,
         planner: str = "rrt", progress: Callable[[Progress], None] | None = None,
         log_level: ou.LogLevel | None = ou.LOG_WARN, **params: Any) -> PlanResult:
    """Plan with PLANNERS[planner] under SimpleSetup; max_nodes defaults to the task file's (else Settings'), and
    w_r weights both the SE(2) space and the search. `progress`, when given, receives a Progress of the search
    about every 0.1 s (the same tree grows with it as without). OMPL's log level is set to `log_level` first
    (WARN: no Info or Debug lines); pass e.g. `ompl.util.LOG_INFO` for more, or None to leave it as it is."""
    if not 0 < time_limit <= MAX_TIME_LIMIT:
        raise ValueError(f"time_limit must be > 0 and <= {MAX_TIME_LIMIT:g} s, got {time_limit}")
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; known: {', '.join(PLANNERS)}")
    if log_level is not None:
        ou.setLogLevel(log_level)
    ss = make_setup(problem, w_r=params.get("w_r", Settings.w_r))
    if max_nodes is not None:
        params["max_nodes"] = max_nodes
    cmg = PLANNERS[planner](ss.getSpaceInformation(), problem, seed=seed, **params)
    ss.setPlanner(cmg)
    status = ss.solve(float(time_limit) if progress is None else termination(cmg, float(time_limit), progress))
    if cmg.search is None:
        raise RuntimeError(f"{type(cmg).__name__} failed: {cmg.last_error or status}")
    nodes = cmg.search.tree.nodes
    poses = np.array([n.q for n in nodes])
    parents = np.array([-1 if n.parent is None else n.parent for n in nodes])
    exhausted = cmg.runner.current.exhausted and not cmg.runner.restarts
    stopped_by = None if cmg.search.solved else "max_nodes" if exhausted else "time_limit"
    return PlanResult(cmg.trajectory(), str(status), poses, parents, tuple(cmg.search.tree.path_indices()),
                      cmg.settings(), stopped_by)
