"""EXTEND's physics (paper Algorithm 1's EXTEND and Section V-A's stability), free of OMPL and of any tree.

From a node under one environment contact mode toward a sampled pose: CLOSEST-FEASIBLE-VEL with the node's fingers;
when that is zero, or strays from the motion the mode allows (min_tracking), or there are no fingers, or they
collided, CHANGE-MANIP-CONTACT relocates fingers; FORWARD-INTEGRATE projects the sample on the mode's manifold, cut
at the first pose that passes the goal test, and is cut into `waypoints` pieces. With `stability_margin_min` set, a
motion step whose stability margin (stability.stability_margin) is below it counts as infeasible, and an extension
keeps only its leading pieces whose every step reaches it. The search (search.Search) and the simplifier
(simplification.Simplifier) share this: the world, the settings and the random stream of one tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .contacts import Contacts, LocalContacts, Pair
from .equilibrium import held
from .fingers import Finger, FingerSampler, finger_arrays, finger_pairs, fingers_ok
from .integrate import (RememberingWorld, Segment, Stepping, Stop, World, desired_twist, forward_integrate,
                        steered_twist, with_fingers)
from .mechanics import Physics, Solution, feasibility_depends_on_twist, mean_distance
from .modes import Mode, enumerate_modes
from .settings import Settings
from .stability import margin_reaches, stability_margin
from .tolerances import ZERO_VELOCITY
from .tree import Node

NO_TURN = 1e-6
"""A turn toward q_rand below this (radians) is none: there is no short and long way round, only the one target."""

PAPER_TRACKING = -1.0
"""min_tracking's least value, the paper's rule: every cosine reaches it, so any nonzero feasible twist follows the
mode and fingers are relocated only at zero velocity."""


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


@dataclass(frozen=True)
class Extension:
    """What one EXTEND produced: the fingers it moved the object with, the forces holding the object while they
    were put on (None: the node's own fingers), and its motion cut into consecutive pieces (at least one)."""

    fingers: tuple[Finger, ...]
    relocation: Solution | None
    pieces: tuple[Segment, ...]


class Extender:
    """EXTEND over one problem: the world (contacts and mechanics, World; with `remember` in a separable plane, a
    RememberingWorld), the settings (validated ones: Search and simplify validate them) and random stream `stream`
    of the seed (stream 0: the seed alone; k > 0: (seed, k))."""

    def __init__(self, problem, settings: Settings, stream: int = 0, remember: bool = False):
        self.problem = problem
        self.settings = settings
        self.sampler = FingerSampler(problem)
        physics = Physics.from_problem(problem)
        world = RememberingWorld if remember and physics.plane.separable else World
        self.world = world(problem.obj, problem.environment, physics, problem, settings.solver)
        self.rng = np.random.default_rng(settings.seed if stream == 0 else [settings.seed, stream])
        self.margin_length = mean_distance(problem.obj.vertices)

    def configure(self, settings: Settings) -> None:
        """Take new (validated) parameters; the world's QP backend follows their solver."""
        self.settings = settings
        self.world = replace(self.world, solver=settings.solver)

    def holds_at(self, q: ArrayLike, fingers: tuple[Finger, ...]) -> bool:
        """Whether the object can stay at q: the fingers and the environment contacts, all sticking, hold it
        (equilibrium.held, the verifier's test); with the goal's at_rest in the goal region, the environment alone."""
        if self.problem.goal_at_rest and self.problem.in_goal(q):
            fingers = ()
        return held(self.problem, self.world.physics, q, *finger_arrays(fingers))

    def extend(self, node: Node, q_rand: ArrayLike, mode: tuple[Mode, ...],
               should_stop: Callable[[], bool] = lambda: False) -> Extension | None:
        """EXTEND(m, q_near, q_rand) from the node: None when the object did not move (or, with
        stability_margin_min, its first piece of motion was not stable enough)."""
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
        return Extension(fingers, relocation, tuple(pieces)) if pieces else None

    def integrate(self, node: Node, fingers: tuple[Finger, ...], mode: tuple[Mode, ...], target: ArrayLike,
                  first: Solution, should_stop: Callable[[], bool] = lambda: False, until_closest: bool = False,
                  paths: dict[tuple, Segment] | None = None) -> Segment:
        """FORWARD-INTEGRATE from the node toward target with the fingers under the mode (first: the first step's
        solution), at most max_steps_factor steps per h of distance, cut at the first pose that passes the goal
        test (_cut_at_goal); with until_closest, ended at its closest approach to the target (Stepping). With
        `paths`, where the world shares them (World.shares_paths), a segment that no finger ended is remembered there
        per (pose, mode, target, until_closest), and the same motion with other fingers follows it
        (integrate.with_fingers): the same segment for less work."""
        distance = float(np.linalg.norm(desired_twist(node.q, target)))
        max_steps = self.settings.max_steps_factor * max(1, math.ceil(distance / self.settings.h))
        stepping = Stepping(self.settings.h, max_steps, self.settings.min_tracking, should_stop, until_closest)
        shared = paths is not None and self.world.shares_paths
        key = (node.q.tobytes(), mode, np.asarray(target, dtype=float).tobytes(), until_closest)
        if shared and key in paths:
            return self._cut_at_goal(with_fingers(self.world, paths[key], fingers, first), fingers)
        segment = forward_integrate(self.world, node.q, target, fingers, node.contacts, mode, stepping, first)
        if shared and segment.stop not in (Stop.INFEASIBLE, Stop.FINGER_COLLISION, Stop.INTERRUPTED):
            paths[key] = segment
        return self._cut_at_goal(segment, fingers)

    def first_motion(self, node: Node, fingers: tuple[Finger, ...], mode: tuple[Mode, ...],
                     targets: tuple[np.ndarray, ...]) -> tuple[np.ndarray, Solution] | None:
        """The first target toward which CLOSEST-FEASIBLE-VEL is a nonzero feasible twist that follows the mode's
        motion (World.follows_mode with min_tracking: fingers that can push the object only well away from it count
        as not moving it, and CHANGE-MANIP-CONTACT looks for better ones; min_tracking -1 is the paper's rule,
        relocate only at zero velocity) and whose step is stable enough (see _stable), with that solution; None if
        there is none. Where feasibility does not depend on the desired twist
        (mechanics.feasibility_depends_on_twist), an infeasible answer ends the search."""
        for target in targets:
            v_desired = steered_twist(node.q, target, self.settings.h)
            solution = self.world.solve(node.q, fingers, node.contacts, mode, v_desired)
            if not solution.feasible and not feasibility_depends_on_twist(self.world.physics, self.world.solver):
                return None
            if (solution.feasible and float(np.linalg.norm(solution.v)) >= ZERO_VELOCITY
                    and self.world.follows_mode(node.q, node.contacts, mode, v_desired, solution.v,
                                                self.settings.min_tracking)
                    and self._stable(node.q, fingers, node.contacts, mode, solution.v)):
                return target, solution
        return None

    def change_fingers(self, node: Node, mode: tuple[Mode, ...], targets: tuple[np.ndarray, ...]
                       ) -> tuple[tuple[Finger, ...], Solution, np.ndarray, Solution] | None:
        """CHANGE-MANIP-CONTACT: keep a random subset of the fingers (held in static equilibrium), resample the
        rest collision-free; a set that lets the object move under the mode toward a target is a candidate.
        Within relocation_attempts tries, the first candidate, or of the first relocation_candidates candidates the
        one whose first motion step has the largest stability margin (the earliest among equals). Returns the
        fingers, the forces holding the object while they change, the target and the first step's solution."""
        if not self.fingers_can_move(node, mode, targets):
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

    def fingers_can_move(self, node: Node, mode, targets) -> bool:
        """False when no finger placement can move the object under the mode toward a target: in the vertical plane
        the twist of eq. 5 is the desired twist projected on the mode's velocity constraints, whatever the fingers,
        and on the table with min_tracking a motion must follow that projection (World.follows_mode), so either way
        a projection shorter than ZERO_VELOCITY toward every target makes relocating them futile."""
        if not self.world.physics.plane.separable and self.settings.min_tracking <= PAPER_TRACKING:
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
