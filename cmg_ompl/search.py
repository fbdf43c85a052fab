"""The contact-mode guided tree search (paper Algorithm 1), free of OMPL.

Each iteration samples an object pose (the goal with probability `goal_bias`), picks a tree node, enumerates the
node's environment contact modes and EXTENDs under each: CLOSEST-FEASIBLE-VEL with the node's fingers; when that
is zero (or there are no fingers, or they collided) CHANGE-MANIP-CONTACT relocates fingers; FORWARD-INTEGRATE
projects the sample on the mode's manifold and the end pose becomes a new node.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from . import se2
from .fingers import Finger, fingers_ok, initial_fingers, sample_fingers
from .geometry import Contacts
from .integrate import Segment, Stop, World, desired_twist, forward_integrate, steered_twist
from .mechanics import DEFAULT_SOLVER, Physics, Solution
from .modes import enumerate_modes
from .tolerances import ZERO_VELOCITY
from .trajectory import Step, Trajectory, contacts_at, fingers_at

TRAPPED_DISTANCE = 1e-3
"""An extension that moves the object less than this (eq. 8 metric) adds no node, nor does one this close to a node."""


@dataclass(frozen=True)
class Settings:
    """The planner's parameters; one set serves every problem. Ranges are the sensible ones, not hard limits."""

    seed: int = 0                      # any int
    goal_bias: float = 0.75            # [0, 1]: probability 1 - p of steering toward the goal
    goal_expansion: str = "greedy"     # "greedy": goal-closest unexpanded node (the original code); "nearest"
    w_r: float = 1.0                   # (0, 10]: rotation weight of the eq. 8 metric
    h: float = 0.2                     # (0, 1]: forward-integration step length
    max_nodes: int = 200               # >= 1: cap on extension nodes (waypoints not counted)
    max_steps_factor: int = 10         # >= 1: integration steps allowed per h of distance to the sample
    relocation_attempts: int = 10      # >= 1: tries of CHANGE-MANIP-CONTACT per extension
    waypoints: int = 2                 # >= 0: intermediate poses of each new edge added as nodes too
    solver: str = DEFAULT_SOLVER       # QP backend: "daqp", "proxqp", "quadprog" or any qpsolvers name

    def validated(self) -> "Settings":
        """Self, or ValueError naming the parameter that is out of range."""
        checks = {
            "goal_bias": 0.0 <= self.goal_bias <= 1.0,
            "goal_expansion": self.goal_expansion in ("greedy", "nearest"),
            "w_r": self.w_r > 0.0 and math.isfinite(self.w_r),
            "h": 0.0 < self.h <= 1.0,
            "max_nodes": self.max_nodes >= 1,
            "max_steps_factor": self.max_steps_factor >= 1,
            "relocation_attempts": self.relocation_attempts >= 1,
            "waypoints": self.waypoints >= 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"planner parameter {bad[0]} = {getattr(self, bad[0])!r} is out of range")
        return self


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
    modes: list[tuple[str, ...]] | None = field(default=None, repr=False)


def turn_targets(q_near, q_rand) -> tuple[np.ndarray, ...]:
    """q_rand with its angle unwrapped to turn the short way from q_near, then the long way round."""
    turn = float(se2.wrap_angle(q_rand[2] - q_near[2]))
    short = np.array([q_rand[0], q_rand[1], q_near[2] + turn])
    if abs(turn) < 1e-6:
        return (short,)
    return short, short - np.array([0.0, 0.0, math.copysign(2.0 * math.pi, turn)])


class Search:
    """Algorithm 1 over one problem; `run` may be called again to grow the same tree."""

    def __init__(self, problem, settings: Settings, start=None):
        self.problem = problem
        self.settings = settings.validated()
        self.world = World(problem.obj, problem.environment, Physics.from_problem(problem), problem)
        self.rng = np.random.default_rng(settings.seed)
        q0 = np.array(problem.start if start is None else start, dtype=float)
        self.nodes: list[Node] = [Node(q0, initial_fingers(problem), self.world.contacts(q0))]
        self._poses = [q0]
        self._goal_distances = [problem.goal_distance(q0)]
        self.extensions = 0
        self.goal_index: int | None = 0 if problem.in_goal(q0) else None

    # -- tree queries ------------------------------------------------------------------------------------------

    def distances(self, q) -> np.ndarray:
        """Eq. 8 distance from every node to q."""
        poses = np.array(self._poses)
        return (np.hypot(poses[:, 0] - q[0], poses[:, 1] - q[1])
                + self.settings.w_r * np.abs(se2.wrap_angle(poses[:, 2] - q[2])))

    def goal_distances(self) -> np.ndarray:
        """Goal-ellipse distance of every node (<= 1 inside the goal)."""
        return np.array(self._goal_distances)

    def best_index(self) -> int:
        """The goal node if one was reached, else the node closest to the goal."""
        return self.goal_index if self.goal_index is not None else int(np.argmin(self.goal_distances()))

    def path_indices(self, index: int | None = None) -> list[int]:
        """Node indices from the start to `index` (default: the best node)."""
        i = self.best_index() if index is None else index
        chain = []
        while i is not None:
            chain.append(i)
            i = self.nodes[i].parent
        return chain[::-1]

    @property
    def solved(self) -> bool:
        return self.goal_index is not None

    @property
    def exhausted(self) -> bool:
        return self.extensions >= self.settings.max_nodes

    # -- the loop ----------------------------------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> bool:
        """Grow the tree until the goal is reached, the node cap is hit, or should_stop(); True when solved."""
        while not self.solved and not self.exhausted and not should_stop():
            q_rand, index = self._sample()
            self._expand(index, q_rand, should_stop)
        return self.solved

    def _sample(self) -> tuple[np.ndarray, int]:
        """SAMPLE-OBJECT-CONFIG and NEAREST-NEIGHBOR."""
        goal = np.asarray(self.problem.goal, dtype=float)
        if self.rng.random() < self.settings.goal_bias:
            if self.settings.goal_expansion == "greedy":
                open_nodes = [i for i, n in enumerate(self.nodes) if not n.expanded]
                if open_nodes:
                    distances = self.goal_distances()[open_nodes]
                    index = open_nodes[int(np.argmin(distances))]
                    self.nodes[index].expanded = True
                    return goal, index
            return goal, int(np.argmin(self.distances(goal)))
        bounds = np.asarray(self.problem.bounds, dtype=float)
        q_rand = self.rng.uniform(bounds[:, 0], bounds[:, 1])
        return q_rand, int(np.argmin(self.distances(q_rand)))

    def modes_of(self, index: int) -> list[tuple[str, ...]]:
        """CONTACT-MODE-ENUMERATION at a node, cached."""
        node = self.nodes[index]
        if node.modes is None:
            node.modes = enumerate_modes(node.contacts.points, node.contacts.normals)
        return node.modes

    def _expand(self, index: int, q_rand, should_stop) -> None:
        for mode in self.modes_of(index):
            if should_stop() or self.solved or self.exhausted:
                return
            self.extend(index, q_rand, mode, should_stop)

    def extend(self, index: int, q_rand, mode: tuple[str, ...], should_stop=lambda: False) -> int | None:
        """EXTEND(m, q_near, q_rand): the index of the new node, or None when the object did not move."""
        node = self.nodes[index]
        targets = turn_targets(node.q, q_rand)
        fingers, relocation, target = node.fingers, None, None
        collided = node.segment is not None and node.segment.stop is Stop.FINGER_COLLISION
        if fingers and not collided:
            target = next((t for t in targets if self._moves(node, fingers, mode, t)), None)
        if target is None:
            change = self.change_fingers(node, mode, targets)
            if change is None:
                return None
            fingers, relocation, target = change
        distance = float(np.linalg.norm(desired_twist(node.q, target)))
        max_steps = self.settings.max_steps_factor * max(1, math.ceil(distance / self.settings.h))
        segment = forward_integrate(self.world, node.q, target, fingers, node.contacts, mode, h=self.settings.h,
                                    max_steps=max_steps, solver=self.settings.solver, should_stop=should_stop)
        segment = self._cut_at_goal(segment)
        if not segment.moved or self._near_node(segment.poses[-1]):
            return None
        self.extensions += 1
        return self._add_edge(index, fingers, relocation, segment)

    def _moves(self, node: Node, fingers, mode, target) -> bool:
        """True when CLOSEST-FEASIBLE-VEL toward target is a nonzero feasible twist."""
        v_desired = steered_twist(node.q, target, self.settings.h)
        solution = self.world.solve(node.q, fingers, node.contacts, mode, v_desired, self.settings.solver)
        return solution.feasible and float(np.linalg.norm(solution.v)) >= ZERO_VELOCITY

    def change_fingers(self, node: Node, mode, targets) -> tuple[tuple[Finger, ...], Solution, np.ndarray] | None:
        """CHANGE-MANIP-CONTACT: keep a random subset of the fingers (held in static equilibrium), resample the
        rest collision-free, and accept the first set that lets the object move under the mode toward a target."""
        count = self.problem.fingers.count
        for _ in range(self.settings.relocation_attempts):
            keep = int(self.rng.integers(0, len(node.fingers))) if node.fingers else 0
            kept = tuple(sorted(self.rng.choice(len(node.fingers), size=keep, replace=False).tolist())
                         ) if keep else ()
            kept_fingers = tuple(node.fingers[i] for i in kept)
            hold = self.world.hold(node.q, kept_fingers, node.contacts, self.settings.solver)
            if not hold.feasible:
                continue
            missing = [k for k in range(count) if k not in {f.index for f in kept_fingers}]
            fresh = sample_fingers(self.problem, self.rng, missing)
            if not fingers_ok(self.problem, self.world.env, fresh, node.q):
                continue
            fingers = tuple(sorted(kept_fingers + tuple(fresh), key=lambda f: f.index))
            target = next((t for t in targets if self._moves(node, fingers, mode, t)), None)
            if target is not None:
                return fingers, self._relocation_forces(node, kept_fingers, hold), target
        return None

    def _relocation_forces(self, node: Node, kept: tuple[Finger, ...], hold: Solution) -> Solution:
        """The equilibrium forces during a relocation, listed for the node's old fingers (released ones: zero)."""
        kept_forces = dict(zip((f.index for f in kept), hold.finger_forces))
        forces = np.array([kept_forces.get(f.index, np.zeros(2)) for f in node.fingers]).reshape(-1, 2)
        return replace(hold, finger_forces=forces)

    def _cut_at_goal(self, segment: Segment) -> Segment:
        """The segment up to its first pose inside the goal region (the whole segment if none is)."""
        inside = [k for k in range(1, len(segment.poses)) if self.problem.in_goal(segment.poses[k])]
        if not inside:
            return segment
        k = inside[0]
        end_contacts = self.world.contacts(segment.poses[k])
        return Segment(segment.poses[:k + 1], segment.contacts[:k], segment.modes[:k], segment.solutions[:k],
                       end_contacts, Stop.REACHED)

    def _near_node(self, q) -> bool:
        return float(self.distances(q).min()) < TRAPPED_DISTANCE

    def _add_edge(self, parent: int, fingers, relocation: Solution | None, segment: Segment) -> int:
        """Add the segment's end as a node, after `waypoints` intermediate nodes that split it."""
        n = len(segment.solutions)
        cuts = sorted({round(n * (i + 1) / (self.settings.waypoints + 1)) for i in range(self.settings.waypoints)}
                      - {0, n})
        start = 0
        for end in cuts + [n]:
            piece = Segment(segment.poses[start:end + 1], segment.contacts[start:end], segment.modes[start:end],
                            segment.solutions[start:end],
                            segment.end_contacts if end == n else segment.contacts[end],
                            segment.stop if end == n else Stop.REACHED)
            parent = self._add_node(Node(piece.poses[-1], fingers, piece.end_contacts, parent, piece,
                                         relocation if start == 0 else None, waypoint=end != n))
            start = end
        return parent

    def _add_node(self, node: Node) -> int:
        self.nodes.append(node)
        self._poses.append(node.q)
        self._goal_distances.append(self.problem.goal_distance(node.q))
        index = len(self.nodes) - 1
        if self.goal_index is None and self._goal_distances[-1] <= 1.0:
            self.goal_index = index
        return index

    def settings_dict(self) -> dict:
        """The parameters as a plain dict."""
        return asdict(self.settings)

    def trajectory(self, planning_time_s: float = 0.0) -> Trajectory:
        """Every step of the path to the best node, start to end (see cmg_ompl.trajectory)."""
        path = self.path_indices()
        steps: list[Step] = []
        for parent, child in zip(path, path[1:]):
            before, node = self.nodes[parent], self.nodes[child]
            if node.relocation is not None:
                rest = ("fixed",) * len(before.contacts)
                steps.append(Step(tuple(before.q), fingers_at(before.fingers, node.relocation.finger_forces),
                                  contacts_at(before.contacts, rest, node.relocation.env_forces)))
            segment = node.segment
            for k, solution in enumerate(segment.solutions):
                steps.append(Step(tuple(segment.poses[k]), fingers_at(node.fingers, solution.finger_forces),
                                  contacts_at(segment.contacts[k], segment.modes[k], solution.env_forces)))
        last = self.nodes[path[-1]]
        hold = self.world.hold(last.q, last.fingers, last.contacts, self.settings.solver)
        steps.append(Step(tuple(last.q), fingers_at(last.fingers, hold.finger_forces if hold.feasible else None),
                          contacts_at(last.contacts, ("fixed",) * len(last.contacts),
                                      hold.env_forces if hold.feasible else None)))
        return Trajectory(problem=self.problem.name, solved=self.solved, seed=self.settings.seed,
                          planning_time_s=planning_time_s, steps=tuple(steps),
                          tree_nodes=sum(1 for n in self.nodes if not n.waypoint), path_nodes=len(path))
