"""Point fingers on the object's boundary: sampling, world positions and the workspace/clearance test.

A finger is fixed to the object: its point and inward normal are in the object frame and move with it. Its
collision shape is a world-axis-aligned square of side `problem.fingers.size` centred on the point; only the
environment is checked against it (half the square lies inside the object).
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from cmg_ompl import se2
from cmg_ompl.contacts import Environment, Pair

if TYPE_CHECKING:
    from .problem import Problem


@dataclass(frozen=True)
class Finger:
    """Finger `index` (workspace `index` belongs to it) touching object edge `edge` at `point` (object frame),
    pushing along that edge's inward `normal`."""

    index: int
    edge: int
    point: tuple[float, float]
    normal: tuple[float, float]


def allowed_edges(problem: Problem) -> np.ndarray:
    """The object edges a finger may touch: all but problem.fingers.forbidden_edges, in increasing order."""
    forbidden = set(problem.fingers.forbidden_edges)
    edges = np.array([k for k in range(len(problem.obj.vertices)) if k not in forbidden], dtype=int)
    if not len(edges):
        raise ValueError("every object edge is forbidden to the fingers")
    return edges


class FingerSampler:
    """Draws finger placements uniformly by length over the allowed edges' union (built once per problem).

    Draws u ~ U[0, L) with L the allowed edges' total length and walks u along them in order: the edge k whose
    cumulative length interval holds u gets the point start_k + (u - before_k) d_k.
    """

    def __init__(self, problem) -> None:
        obj = problem.obj
        self._edges = allowed_edges(problem).tolist()
        self._lengths = obj.edge_lengths[self._edges].tolist()
        self._ends = list(itertools.accumulate(self._lengths))
        self._starts = obj.edge_starts[self._edges].tolist()
        self._directions = obj.edge_directions[self._edges].tolist()
        self._normals = [tuple(n) for n in obj.inward_normals[self._edges].tolist()]

    def sample(self, rng: np.random.Generator, indices: Sequence[int]) -> tuple[Finger, ...]:
        """One finger per index."""
        fingers = []
        for index, u in zip(indices, (rng.random(len(indices)) * self._ends[-1]).tolist()):
            slot = min(bisect.bisect_right(self._ends, u), len(self._edges) - 1)  # u may round up to L
            along = u - (self._ends[slot] - self._lengths[slot])
            (sx, sy), (dx, dy) = self._starts[slot], self._directions[slot]
            fingers.append(Finger(int(index), self._edges[slot], (sx + along * dx, sy + along * dy),
                                  self._normals[slot]))
        return tuple(fingers)


def finger_pairs(fingers: Sequence[Finger]) -> list[Pair]:
    """The fingers' (point, normal) pairs in the object frame, as the mechanics takes them.

    See also finger_arrays, the same as (k, 2) arrays."""
    return [(f.point, f.normal) for f in fingers]


def finger_arrays(fingers: Sequence[Finger]) -> tuple[np.ndarray, np.ndarray]:
    """The fingers' points and normals as (k, 2) arrays in the object frame."""
    points = np.array([f.point for f in fingers], dtype=float).reshape(-1, 2)
    normals = np.array([f.normal for f in fingers], dtype=float).reshape(-1, 2)
    return points, normals


def finger_world_points(fingers: Sequence[Finger], q: ArrayLike) -> list[tuple[float, float]]:
    """The fingers' world points R(theta) p + t with the object at pose q."""
    return se2.to_world(q, [f.point for f in fingers])


def fingers_ok(problem: Problem, env: Environment, fingers: Sequence[Finger], q: ArrayLike) -> bool:
    """True when every finger's world point lies in its workspace box [xmin, ymin, xmax, ymax] (bounds included;
    a problem without workspaces, or a finger whose workspace is None, has no bound) and every finger square is
    clear of the environment."""
    world = finger_world_points(fingers, q)
    workspaces = problem.fingers.workspaces
    if workspaces is not None:
        for finger, (x, y) in zip(fingers, world):
            box = workspaces[finger.index]
            if box is not None and not (box[0] <= x <= box[2] and box[1] <= y <= box[3]):
                return False
    return all(env.square_clear(world, problem.fingers.size))


def initial_fingers(problem: Problem) -> tuple[Finger, ...]:
    """The fingers on the object at the start (problem.start_fingers: (edge, x, y) for finger 0, 1, ...)."""
    normals = problem.obj.inward_normals
    return tuple(Finger(k, edge, (x, y), (float(normals[edge][0]), float(normals[edge][1])))
                 for k, (edge, x, y) in enumerate(problem.start_fingers))


def finger_on(problem: Problem, index: int, point: ArrayLike, normal: ArrayLike) -> Finger:
    """Finger `index` at an object-frame point with an inward normal, as a plan file gives it: on the allowed edge
    whose inward normal is nearest that normal, the edge nearest the point among equals."""
    obj = problem.obj
    p, n = np.asarray(point, dtype=float), np.asarray(normal, dtype=float)
    edges = allowed_edges(problem)
    starts, directions = obj.edge_starts[edges], obj.edge_directions[edges]
    along = np.clip(np.einsum("ij,ij->i", p - starts, directions), 0.0, obj.edge_lengths[edges])
    gaps = np.linalg.norm(p - starts - along[:, None] * directions, axis=1)
    turns = np.linalg.norm(obj.inward_normals[edges] - n, axis=1)
    edge = int(edges[np.lexsort((gaps, np.round(turns, 9)))[0]])
    return Finger(int(index), edge, (float(p[0]), float(p[1])), (float(n[0]), float(n[1])))
