"""CMGPlanner (Algorithm 1) and CMGRandomTree (Algorithm 2) as `ompl.base.Planner`s over the SE(2) space of
`make_setup`; they share the search, its physics and its parameters, and differ only in the Search loop.

OMPL's Python bindings cannot declare planner parameters, so the planner keeps one `settings.Settings` value,
`settings()`, and each of its fields (declared once, with its range, in settings.PARAMS) is an attribute that reads
it and, when set, replaces it by a validated copy (ValueError on a value outside its range). The search measures
distance with w_r, so the planner refuses (ValueError) a w_r other than its SE(2) space's rotation weight, at
construction and when set, rather than change the space that other planners and the projection share. Rules from
the OMPL notes: no getPlannerData, printProperties or printSettings on the subclass, always return an
`ob.PlannerStatus`, call the base setup/clear, catch everything in solve.

As every OMPL planner does, it plans to its ProblemDefinition's goal (`planning_problem`: the task itself under the
task's own EllipseGoal, which make_setup installs; else the task with that goal, goals.with_goal: its isSatisfied,
its distanceGoal, and goal samples to steer toward where it is sampleable). The task's rest requirements apply on
top: a plan ends where the object can stay (and held by the environment alone where the task's goal says at_rest).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any, Callable

from ompl import base as ob
from ompl import geometric as og

from .export import search_trajectory
from .geodesic import geodesic_for
from .restarts import Budget, Restarts, by_geodesic
from .search import RandomTreeSearch, Search
from .settings import PARAMS, Settings, resolve
from .simplification import simplify
from .problem import Problem
from .setup import pose_of, planning_problem, set_pose
from .trajectory import Trajectory

log = logging.getLogger(__name__)


class _Param:
    """A planner attribute that reads one field of the planner's Settings and, set, replaces them by a validated
    copy with the new value."""

    def __init__(self, name: str):
        self.name = name
        self.__doc__ = PARAMS[name].meaning

    def __get__(self, planner: CMGPlanner | None, owner: type) -> Any:
        return self if planner is None else getattr(planner.settings(), self.name)

    def __set__(self, planner: CMGPlanner, value: Any) -> None:
        planner._params = planner._checked(replace(planner.settings(), **{self.name: value}))


def _with_params(cls: type) -> type:
    """The planner class with a _Param attribute per field of Settings."""
    for name in PARAMS:
        setattr(cls, name, _Param(name))
    return cls


@_with_params
class CMGPlanner(ob.Planner):
    """The contact-mode guided RRT; `CMGPlanner(si, problem, seed=1, goal_bias=0.75, ...)`."""

    search_type: type[Search] = Search

    def __init__(self, si, problem, name: str = "CMG", **params):
        super().__init__(si, name)
        self.problem = problem
        self.planning_problem: Problem = problem
        unknown = sorted(set(params) - set(PARAMS))
        if unknown:
            raise ValueError(f"unknown planner parameter {unknown[0]!r}; known: {', '.join(PARAMS)}")
        self._params = self._checked(resolve(problem, params)[1])
        self.runner: Restarts | None = None
        self.search: Search | None = None
        self._trajectory: Trajectory | None = None
        self.planning_time_s = 0.0
        self.last_error: str | None = None

    def settings(self) -> Settings:
        """The current parameters (set them as attributes, before solve or between solves)."""
        return self._params

    def _checked(self, settings: Settings) -> Settings:
        """The parameters, validated; ValueError when w_r is not the rotation weight of the planner's space."""
        settings = settings.validated()
        weight = self.getSpaceInformation().getStateSpace().getSubspaceWeight(1)
        if weight != settings.w_r:
            raise ValueError(f"planner parameter w_r = {settings.w_r!r} differs from the SE(2) space's rotation "
                             f"weight {weight!r}; build the setup with make_setup(problem, w_r={settings.w_r!r})")
        return settings

    def setup(self) -> None:
        super().setup()

    def clear(self) -> None:
        super().clear()
        self.runner = None
        self.search = None
        self.planning_problem = self.problem
        self.planning_time_s = 0.0
        self._trajectory = None

    @property
    def tree(self) -> list:
        """The nodes (pose, fingers, contacts, parent, segment) of the tree that produced the path (with restarts:
        the solved tree, else the one closest to the goal), or [] before solve."""
        return [] if self.search is None else self.search.tree.nodes

    def solve(self, ptc: ob.PlannerTerminationCondition) -> ob.PlannerStatus:
        """Grow the tree until the goal is reached, the node cap is hit or ptc fires; add the path to pdef."""
        try:
            return self._solve(ptc)
        except Exception as error:
            self.last_error = f"{type(error).__name__}: {error}"
            log.exception("%s.solve failed", type(self).__name__)
            return ob.PlannerStatus(ob.PlannerStatus.CRASH)

    def _solve(self, ptc) -> ob.PlannerStatus:
        started = time.perf_counter()
        settings = self._params
        if self.runner is None:
            start = self.getPlannerInputStates().nextStart()
            if start is None:
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
            q0 = pose_of(start)
            self.planning_problem = planning_problem(self.problem, self.getProblemDefinition().getGoal(),
                                                     self.getSpaceInformation())
            detour = float(geodesic_for(self.planning_problem).ratios(q0)[0])

            def new_tree(k: int, budget: Budget) -> Search:
                return self.search_type(self.planning_problem, budget.applied(self._params), start=q0, stream=k,
                                        geodesic=by_geodesic(k, detour))

            self.runner = Restarts(new_tree, settings)
        self.runner.configure(settings)
        if self.runner.current is not None:
            self.runner.current.configure(self.runner.current_budget().applied(settings))
        self._trajectory = None
        solved = self.runner.run(should_stop=lambda: bool(ptc()))
        self.search = self.runner.best
        self.planning_time_s += time.perf_counter() - started
        best = self.search.tree.best_index()
        self._trajectory = self._path(lambda: bool(ptc()))
        self._add_path(best, solved)
        if solved:
            return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)
        if best == 0:
            return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)
        return ob.PlannerStatus(ob.PlannerStatus.APPROXIMATE_SOLUTION)

    def _add_path(self, best: int, solved: bool) -> None:
        si = self.getSpaceInformation()
        path = og.PathGeometric(si)
        state = si.allocState()
        for step in self._trajectory.steps:
            set_pose(state, step.q)
            path.append(state)
        goal = self.getProblemDefinition().getGoal()
        set_pose(state, self.search.tree.nodes[best].q)
        difference = 0.0 if solved else goal.distanceGoal(state) if isinstance(goal, ob.GoalRegion) else math.inf
        self.getProblemDefinition().addSolutionPath(path, not solved, difference, self.getName())

    def trajectory(self) -> Trajectory:
        """Every step of the solution path (or of the path to the closest node when unsolved)."""
        if self.search is None:
            raise RuntimeError(f"{type(self).__name__}.trajectory() needs a solve() first")
        if self._trajectory is None:
            self._trajectory = self._path()
        return self._trajectory

    def _path(self, should_stop: Callable[[], bool] = lambda: False) -> Trajectory:
        """The search's path, simplified (cmg_ompl.simplify, with the planner's seed and settings, until
        should_stop(): in solve, the solve's termination condition) when the simplify parameter is on;
        planning_time_s does not include the simplification."""
        raw = search_trajectory(self.search, self.planning_time_s, self.runner.trees)
        if not self._params.simplify:
            return raw
        return simplify(self.planning_problem, raw, seed=self._params.seed, settings=self.search.settings,
                        should_stop=should_stop)

    def planner_data(self) -> ob.PlannerData:
        """The tree as a decoupled `ob.PlannerData` (vertices: node poses; edges: parent to child)."""
        si = self.getSpaceInformation()
        data = ob.PlannerData(si)
        state = si.allocState()
        for i, node in enumerate(self.tree):
            set_pose(state, node.q)
            vertex = ob.PlannerDataVertex(state)
            if i == 0:
                data.addStartVertex(vertex)
            elif self.search.tree.goal_index == i:
                data.addGoalVertex(vertex)
            else:
                data.addVertex(vertex)
            data.decoupleFromPlanner()
        for i, node in enumerate(self.tree):
            if node.parent is not None:
                data.addEdge(node.parent, i)
        return data


class CMGRandomTree(CMGPlanner):
    """The contact-mode guided random tree of the paper's Algorithm 2: every sample is extended from every node;
    `CMGRandomTree(si, problem, seed=1, ...)` takes CMGPlanner's parameters."""

    search_type = RandomTreeSearch

    def __init__(self, si, problem, name: str = "CMGRandomTree", **params):
        super().__init__(si, problem, name, **params)
