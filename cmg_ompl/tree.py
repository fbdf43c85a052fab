"""The search tree, free of OMPL: its nodes, the eq. 8 queries over them, the goal node and the path to the best node.

As in OMPL's RRT (a small Motion record in a NearestNeighbors structure), a `Node` holds a pose, the fingers that hold
it and the motion from its parent; the `Tree` adds nodes, answers distance queries and keeps the first node that
passes the goal test: in the goal ellipse, and the object rests there (the test `holds` the search passes in).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .fingers import Finger
from .contacts import Contacts
from .integrate import Segment
from .mechanics import Solution
from .modes import Mode

Holds = Callable[[np.ndarray, tuple[Finger, ...]], bool]
"""holds(q, fingers): whether the object can stay at q under the fingers and the environment."""


@dataclass(eq=False)
class Node:
    """One tree node: a pose, the fingers that hold it, its contacts, and the motion that reached it."""

    q: np.ndarray
    fingers: tuple[Finger, ...]
    contacts: Contacts
    parent: int | None = None
    segment: Segment | None = None          # motion from the parent's pose to q, with `fingers`
    relocation: Solution | None = None      # forces at the parent's pose while the fingers changed
    waypoint: bool = False
    expanded: bool = False
    modes: list[tuple[Mode, ...]] | None = field(default=None, repr=False)
    holds: dict[tuple[int, ...], Solution] = field(default_factory=dict, repr=False)  # by kept finger positions
    margins: tuple[float, ...] | None = field(default=None, repr=False)  # of the segment's steps, when computed
    rests: bool | None = field(default=None, repr=False)  # whether the object can stay at q (see Tree.rests)


class Tree:
    """The nodes in the order they were added (node 0 is the root), with their poses and goal-ellipse distances kept
    for vectorised queries under the eq. 8 metric with rotation weight w_r."""

    def __init__(self, problem, root: Node, w_r: float, holds: Holds):
        self.problem = problem
        self.w_r = w_r
        self._holds = holds
        self.nodes: list[Node] = []
        self._poses: list[np.ndarray] = []
        self._goal_distances: list[float] = []
        self.goal_index: int | None = None
        self.add(root)

    def add(self, node: Node) -> int:
        """Append the node and return its index; the first node that passes the goal test becomes the goal node."""
        self.nodes.append(node)
        self._poses.append(node.q)
        self._goal_distances.append(self.problem.goal_distance(node.q))
        index = len(self.nodes) - 1
        if self.goal_index is None and self._goal_reached(index):
            self.goal_index = index
        return index

    def distances(self, q: ArrayLike) -> np.ndarray:
        """Eq. 8 distance from every node to q."""
        return se2.distance(np.array(self._poses), q, self.w_r)

    def goal_region_distances(self) -> np.ndarray:
        """Eq. 8 distance from every node to its goal point (problem.goal_for: free goal axes cost nothing)."""
        poses = np.array(self._poses)
        return se2.distance(poses, self.problem.goal_for(poses), self.w_r)

    def goal_distances(self) -> np.ndarray:
        """Goal-ellipse distance of every node (<= 1 inside the goal)."""
        return np.array(self._goal_distances)

    def rests(self, index: int) -> bool:
        """Whether the object can stay at the node under its fingers (the `holds` test), computed once per node."""
        node = self.nodes[index]
        if node.rests is None:
            node.rests = self._holds(node.q, node.fingers)
        return node.rests

    def _goal_reached(self, index: int) -> bool:
        """The goal test: the node lies in the goal region (problem.in_goal) and the object can stay there (rests)."""
        return bool(self.problem.in_goal(self.nodes[index].q)) and self.rests(index)

    def best_index(self) -> int:
        """The goal node if one was reached, else the node closest to the goal where the object can stay (the root
        if none is: a plan must end at rest)."""
        if self.goal_index is not None:
            return self.goal_index
        order = np.argsort(self.goal_distances(), kind="stable").tolist()
        return next((i for i in order if self.rests(i)), 0)

    def path_indices(self, index: int | None = None) -> list[int]:
        """Node indices from the root to `index` (default: the best node)."""
        i = self.best_index() if index is None else index
        chain = []
        while i is not None:
            chain.append(i)
            i = self.nodes[i].parent
        return chain[::-1]
