"""The contact-mode guided tree search (paper Algorithms 1 and 2), free of OMPL.

Each iteration samples an object pose (the goal with probability `goal_bias`; on the goal's free axes each node is
steered to keep its own value), picks tree nodes (Algorithm 1: one, the nearest; Algorithm 2: all of them),
enumerates each node's environment contact modes and EXTENDs under each: CLOSEST-FEASIBLE-VEL with the node's
fingers; when that is zero, or strays from the motion the mode allows (min_tracking), or there are no fingers, or
they collided, CHANGE-MANIP-CONTACT relocates fingers; FORWARD-INTEGRATE projects the sample on the mode's
manifold and the end pose becomes a new node. With `stability_margin_min` set (paper Section V-A), a motion step
whose stability margin (stability.stability_margin) is below it counts as infeasible, and a new edge keeps only its
leading waypoint pieces whose every step reaches it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .contacts import Contacts, LocalContacts, Pair
from .fingers import Finger, FingerSampler, finger_arrays, finger_pairs, fingers_ok, initial_fingers
from .equilibrium import held
from .geodesic import geodesic_for
from .export import path_trajectory
from .integrate import Segment, Stepping, Stop, World, desired_twist, forward_integrate, steered_twist
from .mechanics import Physics, Solution, feasibility_depends_on_twist, mean_distance
from .modes import Mode, enumerate_modes
from .settings import Settings
from .stability import margin_reaches, stability_margin
from .tolerances import ZERO_VELOCITY
from .trajectory import Trajectory
from .tree import Node, Tree

TRAPPED_DISTANCE = 0.03
"""An extension that moves the object less than this (eq. 8 metric) adds no node, nor does one this close to a node:
the original's threshold 1e-3 on its squared metric (docs/original_code.md §2.10), about 0.03 as a length. Tiny
moves would otherwise spend the node budget where the tree is stuck (with 1e-3, P7 solved 4 of 10 seeds; with 0.03,
7; with 0.05, 6)."""


NO_TURN = 1e-6
"""A turn toward q_rand below this (radians) is none: there is no short and long way round, only the one target."""


def turn_targets(q_near: ArrayLike, q_rand: ArrayLike) -> tuple[np.ndarray, ...]:
    """q_rand with its angle unwrapped to turn the short way from q_near, then the long way round."""
    turn = float(se2.wrap_angle(q_rand[2] - q_near[2]))
    short = np.array([q_rand[0], q_rand[1], q_near[2] + turn])
    if abs(turn) < NO_TURN:
        return (short,)
    return short, short - np.array([0.0, 0.0, math.copysign(2.0 * math.pi, turn)])


def node_modes(node: Node) -> list[tuple[Mode, ...]]:
    """CONTACT-MODE-ENUMERATION at the node's contacts, computed once and kept in node.modes."""
    if node.modes is None:
        node.modes = enumerate_modes(node.contacts.points, node.contacts.normals)
    return node.modes


def _object_frame(q, fingers: tuple[Finger, ...], contacts: Contacts) -> tuple[float, list[Pair], LocalContacts]:
    """(theta, the fingers, the contacts), the fingers and contacts in the object frame at q."""
    return float(q[2]), finger_pairs(fingers), contacts.in_object_frame(q)


class Search:
    """Algorithm 1 over one problem; `run` may be called again to grow the same tree. Tree `stream` k > 0 of a run
    with restarts draws from the random stream (seed, k); stream 0 from the seed alone. With `geodesic`, goal-directed
    choices and targets follow the grid geodesic around obstacles (geodesic.Geodesic) instead of the straight line."""

    def __init__(self, problem, settings: Settings, start=None, stream: int = 0, geodesic: bool = False):
        self.problem = problem
        self.settings = settings.validated()
        self.sampler = FingerSampler(problem)
        self.world = World(problem.obj, problem.environment, Physics.from_problem(problem), problem, settings.solver)
        self.rng = np.random.default_rng(settings.seed if stream == 0 else [settings.seed, stream])
        q0 = np.array(problem.start if start is None else start, dtype=float)
        self.tree = Tree(problem, Node(q0, initial_fingers(problem), self.world.contacts(q0)), settings.w_r,
                         self.holds_at)
        self.extensions = 0
        self.failed_attempts = 0
        self.margin_length = mean_distance(problem.obj.vertices)
        self.geodesic = geodesic_for(problem) if geodesic else None
        self._ratios = np.ones(0)

    def holds_at(self, q: ArrayLike, fingers: tuple[Finger, ...]) -> bool:
        """Whether the object can stay at q: the fingers and the environment contacts, all sticking, hold it
        (equilibrium.held, the verifier's test); with the goal's at_rest in the goal region, the environment alone."""
        if self.problem.goal_at_rest and self.problem.in_goal(q):
            fingers = ()
        return held(self.problem, self.world.physics, q, *finger_arrays(fingers))

    def configure(self, settings: Settings) -> None:
        """Take new parameters for the next run; the tree's metric follows their w_r, the world's QP backend their
        solver."""
        self.settings = settings.validated()
        self.tree.w_r = settings.w_r
        self.world = replace(self.world, solver=settings.solver)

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
        if self.rng.random() < self.settings.goal_bias:
            return np.asarray(self.problem.goal, dtype=float), True
        bounds = np.asarray(self.problem.bounds, dtype=float)
        return self.rng.uniform(bounds[:, 0], bounds[:, 1]), False

    def _open_nodes(self, to_goal: bool) -> list[int]:
        """For a goal sample under greedy goal expansion, the nodes not yet extended toward the goal; else []."""
        if not to_goal or self.settings.goal_expansion != "greedy":
            return []
        return [i for i, n in enumerate(self.tree.nodes) if not n.expanded]

    def modes_of(self, index: int) -> list[tuple[Mode, ...]]:
        """CONTACT-MODE-ENUMERATION at a tree node, cached (node_modes)."""
        return node_modes(self.tree.nodes[index])

    def _expand(self, index: int, q_rand, should_stop) -> None:
        for mode in self.modes_of(index):
            if self._done(should_stop):
                return
            added = self.extend(index, q_rand, mode, should_stop)
            self.failed_attempts = 0 if added is not None else self.failed_attempts + 1

    def extend(self, index: int, q_rand: ArrayLike, mode: tuple[Mode, ...],
               should_stop: Callable[[], bool] = lambda: False) -> int | None:
        """EXTEND(m, q_near, q_rand): the index of the new node, or None when the object did not move (or, with
        stability_margin_min, its first piece of motion was not stable enough)."""
        node = self.tree.nodes[index]
        targets = turn_targets(node.q, q_rand)
        fingers, relocation = node.fingers, None
        collided = node.segment is not None and node.segment.stop is Stop.FINGER_COLLISION
        motion = self.first_motion(node, fingers, mode, targets) if fingers and not collided else None
        if motion is None:
            change = self.change_fingers(node, mode, targets)
            if change is None:
                return None
            fingers, relocation, target, first = change
        else:
            target, first = motion
        segment = self.integrate(node, fingers, mode, target, first, should_stop)
        if not segment.moved:
            return None
        pieces = self._stable_prefix(fingers, self._pieces(segment))
        if not pieces or self._near_node(pieces[-1].poses[-1]):
            return None
        self.extensions += 1
        return self._add_pieces(index, fingers, relocation, pieces)

    def integrate(self, node: Node, fingers: tuple[Finger, ...], mode: tuple[Mode, ...], target: ArrayLike,
                  first: Solution, should_stop: Callable[[], bool] = lambda: False) -> Segment:
        """FORWARD-INTEGRATE from the node toward target with the fingers under the mode (first: the first step's
        solution), at most max_steps_factor steps per h of distance, cut at the first pose that passes the goal
        test (_cut_at_goal)."""
        distance = float(np.linalg.norm(desired_twist(node.q, target)))
        max_steps = self.settings.max_steps_factor * max(1, math.ceil(distance / self.settings.h))
        stepping = Stepping(self.settings.h, max_steps, self.settings.min_tracking, should_stop)
        segment = forward_integrate(self.world, node.q, target, fingers, node.contacts, mode, stepping, first)
        return self._cut_at_goal(segment, fingers)

    def first_motion(self, node: Node, fingers: tuple[Finger, ...], mode: tuple[Mode, ...],
                     targets: tuple[np.ndarray, ...]) -> tuple[np.ndarray, Solution] | None:
        """The first target toward which CLOSEST-FEASIBLE-VEL is a nonzero feasible twist that follows the mode's
        motion (see _tracks_mode) and whose step is stable enough (see _stable), with that solution; None if there
        is none. Where feasibility does not depend on the desired twist (mechanics.feasibility_depends_on_twist), an
        infeasible answer ends the search."""
        for target in targets:
            v_desired = steered_twist(node.q, target, self.settings.h)
            solution = self.world.solve(node.q, fingers, node.contacts, mode, v_desired)
            if not solution.feasible and not feasibility_depends_on_twist(self.world.physics, self.world.solver):
                return None
            if (solution.feasible and float(np.linalg.norm(solution.v)) >= ZERO_VELOCITY
                    and self._tracks_mode(node, mode, v_desired, solution.v)
                    and self._stable(node.q, fingers, node.contacts, mode, solution.v)):
                return target, solution
        return None

    def _tracks_mode(self, node: Node, mode, v_desired, v) -> bool:
        """Whether the twist follows the motion the mode allows toward the target (World.follows_mode with
        min_tracking): fingers that can push the object only well away from it count as not moving it, and
        CHANGE-MANIP-CONTACT looks for better ones. min_tracking -1 is the paper's rule (relocate only at zero
        velocity)."""
        return self.world.follows_mode(node.q, node.contacts, mode, v_desired, v, self.settings.min_tracking)

    def change_fingers(self, node: Node, mode: tuple[Mode, ...], targets: tuple[np.ndarray, ...]
                       ) -> tuple[tuple[Finger, ...], Solution, np.ndarray, Solution] | None:
        """CHANGE-MANIP-CONTACT: keep a random subset of the fingers (held in static equilibrium), resample the
        rest collision-free; a set that lets the object move under the mode toward a target is a candidate.
        Within relocation_attempts tries, the first candidate, or of the first relocation_candidates candidates the
        one whose first motion step has the largest stability margin (the earliest among equals). Returns the
        fingers, the forces holding the object while they change, the target and the first step's solution."""
        if not self._fingers_can_move(node, mode, targets):
            return None
        count = self.problem.fingers.count
        candidates = []
        for _ in range(self.settings.relocation_attempts):
            keep = int(self.rng.integers(0, len(node.fingers))) if node.fingers else 0
            kept = tuple(sorted(self.rng.choice(len(node.fingers), size=keep, replace=False).tolist())
                         ) if keep else ()
            kept_fingers = tuple(node.fingers[i] for i in kept)
            if kept not in node.holds:
                node.holds[kept] = self.world.hold(node.q, kept_fingers, node.contacts)
            hold = node.holds[kept]
            if not hold.feasible:
                continue
            missing = [k for k in range(count) if k not in {f.index for f in kept_fingers}]
            fresh = self.sampler.sample(self.rng, missing)
            if not fingers_ok(self.problem, self.world.env, fresh, node.q):
                continue
            fingers = tuple(sorted(kept_fingers + tuple(fresh), key=lambda f: f.index))
            motion = self.first_motion(node, fingers, mode, targets)
            if motion is None:
                continue
            candidates.append((fingers, self.relocation_forces(node, kept_fingers, hold), *motion))
            if len(candidates) == self.settings.relocation_candidates:
                break
        if not candidates:
            return None
        if len(candidates) == 1:
            return candidates[0]
        return max(candidates, key=lambda c: self.step_margin(node.q, c[0], node.contacts, mode, c[3].v))

    def _fingers_can_move(self, node: Node, mode, targets) -> bool:
        """False when no finger placement can move the object under the mode toward a target: in the vertical plane
        the twist of eq. 5 is the desired twist projected on the mode's velocity constraints, whatever the fingers,
        and on the table with min_tracking a motion must follow that projection (World.follows_mode), so either way
        a projection shorter than ZERO_VELOCITY toward every target makes relocating them futile."""
        if not self.world.physics.plane.separable and self.settings.min_tracking <= -1.0:
            return True
        for target in targets:
            v = self.world.mode_velocity(node.q, node.contacts, mode, steered_twist(node.q, target, self.settings.h))
            if v is not None and float(np.linalg.norm(v)) >= ZERO_VELOCITY:
                return True
        return False

    def relocation_forces(self, node: Node, kept: tuple[Finger, ...], hold: Solution) -> Solution:
        """The equilibrium forces during a relocation, listed for the node's old fingers (released ones: zero)."""
        kept_forces = dict(zip((f.index for f in kept), hold.finger_forces))
        forces = np.array([kept_forces.get(f.index, np.zeros(2)) for f in node.fingers]).reshape(-1, 2)
        return replace(hold, finger_forces=forces)

    def _cut_at_goal(self, segment: Segment, fingers: tuple[Finger, ...]) -> Segment:
        """The segment up to its first pose that passes the goal test (in the goal region, and the fingers and the
        environment hold the object there: holds_at); the whole segment if none does."""
        inside = np.flatnonzero(self.problem.in_goal(segment.poses[1:])) + 1
        k = next((int(k) for k in inside if self.holds_at(segment.poses[k], fingers)), None)
        if k is None:
            return segment
        end_contacts = self.world.contacts(segment.poses[k])
        return Segment(segment.poses[:k + 1], segment.contacts[:k], segment.modes[:k], segment.solutions[:k],
                       end_contacts, Stop.REACHED)

    def _near_node(self, q) -> bool:
        return float(self.tree.distances(q).min()) < TRAPPED_DISTANCE

    def _pieces(self, segment: Segment) -> list[Segment]:
        """The segment cut at `waypoints` evenly spaced steps into consecutive pieces."""
        n = len(segment.solutions)
        cuts = sorted({round(n * (i + 1) / (self.settings.waypoints + 1)) for i in range(self.settings.waypoints)}
                      - {0, n})
        ends = [0, *cuts, n]
        return [Segment(segment.poses[a:b + 1], segment.contacts[a:b], segment.modes[a:b], segment.solutions[a:b],
                        segment.end_contacts if b == n else segment.contacts[b],
                        segment.stop if b == n else Stop.REACHED) for a, b in zip(ends, ends[1:])]

    def _stable_prefix(self, fingers, pieces: list[Segment]) -> list[Segment]:
        """The leading pieces whose every motion step is stable enough (see stable_segment)."""
        for count, piece in enumerate(pieces):
            if not self.stable_segment(fingers, piece):
                return pieces[:count]
        return pieces

    def stable_segment(self, fingers: tuple[Finger, ...], segment: Segment) -> bool:
        """Whether every motion step of the segment is stable enough (see _stable)."""
        return all(self._stable(segment.poses[k], fingers, segment.contacts[k], segment.modes[k], solution.v)
                   for k, solution in enumerate(segment.solutions))

    def _add_pieces(self, parent: int, fingers, relocation: Solution | None, pieces: list[Segment]) -> int:
        """Add the pieces' ends as a chain of nodes: waypoint nodes, then the extension's end node."""
        for k, piece in enumerate(pieces):
            parent = self.tree.add(Node(piece.poses[-1], fingers, piece.end_contacts, parent, piece,
                                        relocation if k == 0 else None, waypoint=k < len(pieces) - 1))
        return parent

    # -- stability margins (paper Section V-A) ------------------------------------------------------------------

    def step_margin(self, q: ArrayLike, fingers: tuple[Finger, ...], contacts: Contacts, modes: Sequence[Mode],
                    v: ArrayLike) -> float:
        """The stability margin of the motion step at q with twist v (stability.stability_margin, in weights).
        The step's forces passed the QP within QP_RESIDUAL: an LP that, at its tighter tolerance, finds them
        infeasible means a margin of zero to that accuracy."""
        margin = stability_margin(self.world.physics, *_object_frame(q, fingers, contacts), modes, v,
                                  length=self.margin_length)
        return 0.0 if margin is None else margin

    def _stable(self, q, fingers, contacts: Contacts, modes, v) -> bool:
        """True when the step's margin reaches stability_margin_min; always when that is None or 0 (the step's
        forces are feasible, so its margin is >= 0)."""
        required = self.settings.stability_margin_min
        return not required or margin_reaches(self.world.physics, *_object_frame(q, fingers, contacts), modes, v,
                                              required, length=self.margin_length, solver=self.world.solver)

    def motion_margins(self, index: int) -> tuple[float, ...]:
        """The stability margin of every motion step of the node's segment (computed once)."""
        node = self.tree.nodes[index]
        if node.margins is None:
            s = node.segment
            node.margins = tuple(self.step_margin(s.poses[k], node.fingers, s.contacts[k], s.modes[k], solution.v)
                                 for k, solution in enumerate(s.solutions))
        return node.margins

    def trajectory(self, planning_time_s: float = 0.0, trees: int = 1) -> Trajectory:
        """The path to the best node as a Trajectory (export.path_trajectory) of a run that grew `trees` trees; the
        motion steps carry their stability margins when stability_margin_min is set."""
        margins = None if self.settings.stability_margin_min is None else self.motion_margins
        return path_trajectory(self.tree, self.world, margins, self.settings.seed, planning_time_s, trees,
                               self.settings.h)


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
