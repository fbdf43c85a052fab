"""Point fingers on the object's boundary: sampling, world positions and the workspace/clearance test.

A finger is fixed to the object: its point and inward normal are in the object frame and move with it. Its
collision shape is a world-axis-aligned square of side `problem.fingers.size` centred on the point; only the
environment is checked against it (half the square lies inside the object).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cmg_ompl import se2
from cmg_ompl.geometry import Environment


@dataclass(frozen=True)
class Finger:
    """Finger `index` (workspace `index` belongs to it) touching object edge `edge` at `point` (object frame),
    pushing along that edge's inward `normal`."""

    index: int
    edge: int
    point: tuple[float, float]
    normal: tuple[float, float]


def allowed_edges(problem) -> np.ndarray:
    """The object edges a finger may touch: all but problem.fingers.forbidden_edges, in increasing order."""
    forbidden = set(problem.fingers.forbidden_edges)
    edges = np.array([k for k in range(len(problem.obj.vertices)) if k not in forbidden], dtype=int)
    if not len(edges):
        raise ValueError("every object edge is forbidden to the fingers")
    return edges


def sample_fingers(problem, rng: np.random.Generator, indices: Sequence[int]) -> tuple[Finger, ...]:
    """One finger per index, uniform by length over the allowed edges' union.

    Draws u ~ U[0, L) with L the allowed edges' total length and walks u along them in order: the edge k whose
    cumulative length interval holds u gets the point start_k + (u - before_k) d_k.
    """
    obj = problem.obj
    edges = allowed_edges(problem)
    lengths = obj.edge_lengths[edges]
    ends = np.cumsum(lengths)
    walked = rng.random(len(indices)) * ends[-1]
    slot = np.minimum(np.searchsorted(ends, walked, side="right"), len(edges) - 1)  # u may round up to L
    chosen = edges[slot]
    along = walked - (ends[slot] - lengths[slot])
    points = obj.edge_starts[chosen] + along[:, None] * obj.edge_directions[chosen]
    normals = obj.inward_normals[chosen]
    return tuple(
        Finger(int(index), int(edge), (float(p[0]), float(p[1])), (float(n[0]), float(n[1])))
        for index, edge, p, n in zip(indices, chosen, points, normals)
    )


def finger_arrays(fingers: Sequence[Finger]) -> tuple[np.ndarray, np.ndarray]:
    """The fingers' points and normals as (k, 2) arrays in the object frame."""
    points = np.array([f.point for f in fingers], dtype=float).reshape(-1, 2)
    normals = np.array([f.normal for f in fingers], dtype=float).reshape(-1, 2)
    return points, normals


def finger_world_points(fingers: Sequence[Finger], q) -> np.ndarray:
    """The fingers' world points R(theta) p + t (k, 2) with the object at pose q."""
    return se2.to_world(q, finger_arrays(fingers)[0])


def fingers_ok(problem, env: Environment, fingers: Sequence[Finger], q) -> bool:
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
    return bool(np.all(env.square_clear(world, problem.fingers.size)))


def initial_fingers(problem) -> tuple[Finger, ...]:
    """The fingers on the object at the start (problem.start_fingers: (edge, x, y) for finger 0, 1, ...)."""
    normals = problem.obj.inward_normals
    return tuple(Finger(k, edge, (x, y), (float(normals[edge][0]), float(normals[edge][1])))
                 for k, (edge, x, y) in enumerate(problem.start_fingers))
