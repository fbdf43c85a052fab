"""The contact-mode guided tree search (paper Algorithms 1 and 2), free of OMPL.

Each iteration samples an object pose (the goal with probability `goal_bias`; on the goal's free axes each node is
steered to keep its own value), picks tree nodes (Algorithm 1: one, the nearest; Algorithm 2: all of them),
enumerates each node's environment contact modes and EXTENDs under each (extender.Extender: the physics, the
stability filter and the random stream); the extension's pieces become a chain of new nodes, unless its end lies
within TRAPPED_DISTANCE of a node. The path to the best node is exported by export.search_trajectory.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from .extender import Extender, Extension, node_modes
from .fingers import initial_fingers
from .geodesic import geodesic_for
from .modes import Mode
from .settings import Settings
from .tree import Node, Tree

TRAPPED_DISTANCE = 0.03
"""An extension that moves the object less than this (eq. 8 metric) adds no node, nor does one this close to a node:
the original's threshold 1e-3 on its squared metric (docs/original_code.md §2.10), about 0.03 as a length. Tiny
moves would otherwise spend the node budget where the tree is stuck (with 1e-3, P7 solved 4 of 10 seeds; with 0.03,
7; with 0.05, 6)."""


class Search:
    """Algorithm 1 over one problem; `run` may be called again to grow the same tree. Tree `stream` k > 0 of a run
    with restarts draws from the random stream (seed, k); stream 0 from the seed alone. With `geodesic`, goal-directed
    choices and targets follow the grid geodesic around obstacles (geodesic.Geodesic) instead of the straight line."""

    def __init__(self, problem, settings: Settings, start=None, stream: int = 0, geodesic: bool = False):
        self.problem = problem
        self.settings = settings.validated()
        self.extender = Extender(problem, self.settings, stream)
        q0 = np.array(problem.start if start is None else start, dtype=float)
        self.tree = Tree(problem, Node(q0, initial_fingers(problem), self.extender.world.contacts(q0)),
                         settings.w_r, self.extender.holds_at)
        self.extensions = 0
        self.failed_attempts = 0
        self.geodesic = geodesic_for(problem) if geodesic else None
        self._ratios = np.ones(0)

    def configure(self, settings: Settings) -> None:
        """Take new parameters for the next run; the tree's metric follows their w_r, the extender's world its QP
        backend their solver."""
        self.settings = settings.validated()
        self.tree.w_r = settings.w_r
        self.extender.configure(self.settings)

    @property
    def solved(self) -> bool:
        return self.tree.goal_index is not None

    @property
    def exhausted(self) -> bool:
        """The node cap reached, or stalled: stall_attempts EXTEND attempts in a row added no node."""
        stall = self.settings.stall_attempts
        return self.extensions >= self.settings.max_nodes or stall is not None and self.failed_attempts >= stall

    def best_goal_distance(self) -> float:
        """The goal-ellipse distance of the best node (Tree.best_index)."""
        return float(self.tree.goal_distances()[self.tree.best_index()])

    # -- the loop ----------------------------------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> bool:
        """Grow the tree until the goal is reached, the node cap is hit, or should_stop(); True when solved."""
        while not self._done(should_stop):
            self._iterate(should_stop)
        return self.solved

    def _done(self, should_stop) -> bool:
        return self.solved or self.exhausted or should_stop()

    def _iterate(self, should_stop) -> None:
        """Algorithm 1: EXTEND toward the sample from its nearest node (for the goal under greedy expansion: from the
        goal-closest node not yet extended toward it) under every mode of that node."""
        q_rand, to_goal = self._sample_pose()
        open_nodes = self._open_nodes(to_goal)
        if open_nodes:
            index = open_nodes[int(np.argmin(self.goal_distances()[open_nodes]))]
            self.tree.nodes[index].expanded = True
        elif to_goal:
            index = int(np.argmin(self.goal_distances(region=True)))
        else:
            index = int(np.argmin(self.tree.distances(q_rand)))
        self._expand(index, self._target(index, q_rand, to_goal), should_stop)

    def goal_distances(self, region: bool = False) -> np.ndarray:
        """Every node's goal-ellipse distance (region: its eq. 8 distance to its goal point, Tree.goal_region_distances)
        with the (x, y) part scaled by the grid geodesic where the node does not see its goal point
        (geodesic.Geodesic); the tree's own distances in a tree without the geodesic or while every node sees it."""
        if self.geodesic is None:
            return self.tree.goal_region_distances() if region else self.tree.goal_distances()
        poses = np.array([node.q for node in self.tree.nodes[len(self._ratios):]])
        if len(poses):
            self._ratios = np.concatenate([self._ratios, self.geodesic.ratios(poses)])
        if not np.any(self._ratios > 1.0):
            return self.tree.goal_region_distances() if region else self.tree.goal_distances()
        poses = np.array([node.q for node in self.tree.nodes])
        if region:
            return self.geodesic.region_distances(poses, self._ratios, self.settings.w_r)
        return self.geodesic.goal_distances(poses, self._ratios)

    def _target(self, index: int, q_rand, to_goal: bool) -> np.ndarray:
        """The pose EXTEND steers node `index` toward: q_rand, or for a goal sample the goal pose with the node's own
        values on the goal's free axes (problem.goal_for), or in a tree steered by the geodesic where an obstacle
        hides that from the node, the furthest point it sees on the grid path toward it (Geodesic.target). A free
        theta thus asks for no turn: steering to the goal's nominal theta would turn the object for nothing, and
        away from where it can stay."""
        if not to_goal:
            return q_rand
        goal = self.problem.goal_for(self.tree.nodes[index].q)
        return goal if self.geodesic is None else self.geodesic.target(self.tree.nodes[index].q, goal)

    def _sample_pose(self) -> tuple[np.ndarray, bool]:
        """SAMPLE-OBJECT-CONFIG: (the goal, True) with probability goal_bias, else (a uniform pose in the bounds,
        False)."""
        if self.extender.rng.random() < self.settings.goal_bias:
            return np.asarray(self.problem.goal, dtype=float), True
        bounds = np.asarray(self.problem.bounds, dtype=float)
        return self.extender.rng.uniform(bounds[:, 0], bounds[:, 1]), False

    def _open_nodes(self, to_goal: bool) -> list[int]:
        """For a goal sample under greedy goal expansion, the nodes not yet extended toward the goal; else []."""
        if not to_goal or self.settings.goal_expansion != "greedy":
            return []
        return [i for i, n in enumerate(self.tree.nodes) if not n.expanded]

    def _expand(self, index: int, q_rand, should_stop) -> None:
        for mode in node_modes(self.tree.nodes[index]):
            if self._done(should_stop):
                return
            added = self.extend(index, q_rand, mode, should_stop)
            self.failed_attempts = 0 if added is not None else self.failed_attempts + 1

    def extend(self, index: int, q_rand: ArrayLike, mode: tuple[Mode, ...],
               should_stop: Callable[[], bool] = lambda: False) -> int | None:
        """EXTEND(m, q_near, q_rand) from node `index` (Extender.extend): the index of the new node, or None when the
        object did not move, its first piece was not stable enough, or it ends within TRAPPED_DISTANCE of a node."""
        extension = self.extender.extend(self.tree.nodes[index], q_rand, mode, should_stop)
        if extension is None or float(self.tree.distances(extension.pieces[-1].poses[-1]).min()) < TRAPPED_DISTANCE:
            return None
        self.extensions += 1
        return self._add_pieces(index, extension)

    def _add_pieces(self, parent: int, extension: Extension) -> int:
        """Add the extension's pieces' ends as a chain of nodes: waypoint nodes, then the extension's end node."""
        pieces = extension.pieces
        for k, piece in enumerate(pieces):
            parent = self.tree.add(Node(piece.poses[-1], extension.fingers, piece.end_contacts, parent, piece,
                                        extension.relocation if k == 0 else None, waypoint=k < len(pieces) - 1))
        return parent


class RandomTreeSearch(Search):
    """Algorithm 2, the random tree of the paper's completeness proof: each sample is extended from every node of
    the tree under every mode of that node (nodes added meanwhile wait for the next sample), with the same EXTEND.
    Under greedy goal expansion a goal sample sweeps only the nodes not yet extended toward the goal (all of them
    once none is left), as Algorithm 1 extends each node toward the goal once."""

    def _iterate(self, should_stop) -> None:
        q_rand, to_goal = self._sample_pose()
        for index in self._open_nodes(to_goal) or range(len(self.tree.nodes)):
            if self._done(should_stop):
                return
            if to_goal:
                self.tree.nodes[index].expanded = True
            self._expand(index, self._target(index, q_rand, to_goal), should_stop)
