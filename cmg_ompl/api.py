"""One call from a task to a plan: `plan(problem) -> PlanResult`, through OMPL's SimpleSetup."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np
from ompl import base as ob
from ompl import util as ou

from .planner import CMGPlanner, CMGRandomTree
from .problem import Problem
from .progress import Progress, termination
from .settings import PLANNER_NAMES, Limits, resolve
from .setup import make_setup
from .trajectory import Trajectory

PLANNERS = dict(zip(PLANNER_NAMES, (CMGPlanner, CMGRandomTree)))
"""The planners by name: Algorithm 1 (the contact-mode guided RRT) and Algorithm 2 (the random tree)."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The trajectory, OMPL's status string, the explored tree, the limits the run had, and for an unsolved run what
    stopped it."""

    trajectory: Trajectory
    status: str
    poses: np.ndarray          # (N, 3) tree node poses
    parents: np.ndarray        # (N,) parent index, -1 for the root
    path_indices: tuple[int, ...]
    settings: dict[str, Any]
    stopped_by: str | None = None  # unsolved: "max_nodes" (the node cap, without restarts), "time_limit" or "stop"
    limits: Limits = Limits()


def plan(problem: Problem, *, time_limit: float | None = None, planner: str | None = None,
         progress: Callable[[Progress], None] | None = None, should_stop: Callable[[], bool] | None = None,
         log_level: ou.LogLevel | None = ou.LOG_WARN, **params: Any) -> PlanResult:
    """Plan with PLANNERS[planner] under SimpleSetup. time_limit, max_nodes and every other parameter not given
    (or None) take the task file's value, else the default (settings.resolve); w_r weights both the SE(2) space and
    the search. `progress`, when given, receives a Progress of the search about every 0.1 s (the same tree grows
    with it as without); `should_stop`, when given, ends the search and the simplification early once it returns
    True (stopped_by "stop"). OMPL's log level is set to `log_level` first (WARN: no Info or Debug lines); pass e.g.
    `ompl.util.LOG_INFO` for more, or None to leave it as it is."""
    limits, settings = resolve(problem, {"time_limit": time_limit, "planner": planner, **params})
    if log_level is not None:
        ou.setLogLevel(log_level)
    ss = make_setup(problem, w_r=settings.w_r)
    cmg = PLANNERS[limits.planner](ss.getSpaceInformation(), problem, **asdict(settings))
    ss.setPlanner(cmg)
    stopped = [False]

    def stop() -> bool:
        stopped[0] = stopped[0] or should_stop()
        return stopped[0]

    ptc = ob.timedPlannerTerminationCondition(limits.time_limit) if progress is None else \
        termination(cmg, limits.time_limit, progress)
    status = ss.solve(ptc if should_stop is None else ob.plannerOrTerminationCondition(
        ptc, ob.PlannerTerminationCondition(stop)))
    if cmg.search is None:
        raise RuntimeError(f"{type(cmg).__name__} failed: {cmg.last_error or status}")
    nodes = cmg.search.tree.nodes
    poses = np.array([n.q for n in nodes])
    parents = np.array([-1 if n.parent is None else n.parent for n in nodes])
    exhausted = cmg.runner.current.exhausted and not cmg.runner.restarts
    stopped_by = None if cmg.search.solved else "max_nodes" if exhausted else "stop" if stopped[0] else "time_limit"
    return PlanResult(cmg.trajectory(), str(status), poses, parents, tuple(cmg.search.tree.path_indices()),
                      asdict(cmg.settings()), stopped_by, limits)
