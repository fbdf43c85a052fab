"""Projected forward integration (paper Section IV-B).

From pose q toward a desired pose q_d under an environment contact mode, with the fingers fixed on the object: each step
steers the body twist toward q_d, projects it on the mode's feasible motions with the closest-feasible-velocity QP
(eq. 5), moves by q <- q * exp(v) (eq. 7), re-detects contacts, and stops at the first event: q_d reached, zero
velocity (q is the closest point of the mode's manifold), no feasible velocity, the fingers pushing the object astray of
the mode's motion (with min_tracking), a finger colliding or leaving its workspace, or a contact appearing or being
lost. A step that would penetrate, at its end or inside (an obstacle corner met and left within one step, found by a
bound on the depth along the step), or lose a contact the mode keeps, is cut by bisection at the event: it ends
touching, as a contact's support holds only while the contact lasts. The desired twist is steered so that the answer,
as the last answer predicts, is h long (see _step_solution): the mode may turn the motion away from q_d, and a desired
twist of length h would then give ever shorter steps. A QP twist longer than the steered one plus two contact distances
of depth correction counts as no feasible velocity: it arises only when the mode's gap-closing equalities a.v = -d
nearly contradict each other (contacts almost in line), and would be a jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .contacts import Contacts, Environment
from .fingers import Finger, finger_pairs, fingers_ok
from .contact_qp import INFEASIBLE
from .mechanics import (Physics, Solution, balancing_forces, closest_feasible_velocity, feasibility_depends_on_twist,
                        mode_velocity)
from .modes import Mode
from .polygons import Polygon
from .qp import DEFAULT_SOLVER
from .tolerances import CONTACT_DISTANCE, PENETRATION, ZERO_VELOCITY

REACHED_DISTANCE = 1e-2
"""The target counts as reached when the remaining twist is shorter than this (the original's 1e-2)."""

CUT_PENETRATION = 0.5 * PENETRATION
"""A step cut at a penetration ends where the depth is at most this: half the valid depth, so that the contact it
ends on leaves the next steps (whose depth correction is a step old) room before PENETRATION."""

LEAF_TRAVEL = 0.01
"""Where the swept bound of a motion's depth (Environment.swept_penetration) stays above PENETRATION, the motion is
halved until no object point travels further than this in a part, whose midpoint's exact depth then decides: the
verifier's sample spacing. For convex pairs the bound is exact off obstacle corners, so the halving settles there."""

_MATCH_DISTANCE = 0.02
_MATCH_NORMAL = 1e-3
_BISECTION_STEPS = 12


class Stop(str, Enum):
    """Why a forward integration ended."""

    REACHED = "reached"
    ZERO_VELOCITY = "zero velocity"
    INFEASIBLE = "no feasible velocity"
    ASTRAY = "fingers astray"
    FINGER_COLLISION = "finger collision"
    NEW_CONTACT = "new contact"
    CONTACT_LOST = "contact lost"
    MAX_STEPS = "max steps"
    INTERRUPTED = "interrupted"
    RECEDING = "receding"


@dataclass(frozen=True, eq=False)
class World:
    """Everything the physics needs about a problem, without OMPL, and the QP backend that solves its QPs."""

    obj: Polygon
    env: Environment
    physics: Physics
    problem: object
    solver: str = DEFAULT_SOLVER

    def contacts(self, q: ArrayLike) -> Contacts:
        """Environment contacts of the object at pose q (world frame)."""
        return self.env.contacts(self.obj, q)

    def penetrates(self, q: ArrayLike, limit: float) -> bool:
        """Whether the object at pose q penetrates the obstacles deeper than limit (Environment.penetrates)."""
        return self.env.penetrates(self.obj, q, limit)

    def swept_penetration(self, q: ArrayLike, xi: ArrayLike, arcs: bool = True, within: float = -math.inf) -> float:
        """A bound on the object's penetration along q exp(t xi), t in [0, 1] (Environment.swept_penetration)."""
        return self.env.swept_penetration(self.obj, q, xi, arcs=arcs, within=within)

    def solve(self, q: ArrayLike, fingers: Sequence[Finger], contacts: Contacts, modes: Sequence[Mode],
              v_desired: ArrayLike) -> Solution:
        """CLOSEST-FEASIBLE-VEL at pose q: eq. 5 with the fingers fixed and the contacts under `modes`."""
        return closest_feasible_velocity(self.physics, float(q[2]), finger_pairs(fingers), contacts.in_object_frame(q),
                                         tuple(modes), v_desired, self.solver)

    def mode_velocity(self, q: ArrayLike, contacts: Contacts, modes: Sequence[Mode], v_desired: ArrayLike
                     ) -> np.ndarray | None:
        """mechanics.mode_velocity at pose q: the desired twist projected on the mode's velocity constraints."""
        return mode_velocity(contacts.in_object_frame(q), tuple(modes), v_desired, self.solver)

    def follows_mode(self, q: ArrayLike, contacts: Contacts, modes: Sequence[Mode], v_desired: ArrayLike, v: ArrayLike,
                     min_tracking: float) -> bool:
        """cos(v, p) >= min_tracking, p = mode_velocity(v_desired): the twist v follows the motion the mode allows
        toward the target; false when that motion is shorter than ZERO_VELOCITY (its direction is then noise).
        Always true with min_tracking -1, and in a separable plane (the vertical), where eq. 5's twist is p whatever
        the fingers."""
        if min_tracking <= -1.0 or self.physics.plane.separable:
            return True
        p = self.mode_velocity(q, contacts, modes, v_desired)
        if p is None:
            return False
        length = float(np.linalg.norm(p))
        return length >= ZERO_VELOCITY and float(v @ p) >= min_tracking * float(np.linalg.norm(v)) * length

    def balance(self, q: ArrayLike, fingers: Sequence[Finger], contacts: Contacts, modes: Sequence[Mode]
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """In a separable plane, the forces of solve at pose q whatever the twist (mechanics.balancing_forces)."""
        return balancing_forces(self.physics, float(q[2]), finger_pairs(fingers), contacts.in_object_frame(q),
                                tuple(modes), self.solver)

    @property
    def shares_paths(self) -> bool:
        """Whether a motion's path is the same for every finger placement up to where the fingers end it
        (with_fingers): in a separable plane, where eq. 5's twist is the mode's projection of v_d whatever the
        fingers, with a backend whose feasibility there does not depend on v_d."""
        return self.physics.plane.separable and not feasibility_depends_on_twist(self.physics, self.solver)

    def hold(self, q: ArrayLike, fingers: Sequence[Finger], contacts: Contacts) -> Solution:
        """Static equilibrium at q with forces: every contact sticking (gaps ignored), the fingers fixed, v = 0."""
        touching = Contacts(contacts.points, contacts.normals, np.zeros(len(contacts)))
        return self.solve(q, fingers, touching, (Mode.FIXED,) * len(contacts), np.zeros(3))


@dataclass(frozen=True, eq=False)
class RememberingWorld(World):
    """A World that, in a separable plane, solves eq. 5 as its two independent halves and remembers each: the least
    forces per (pose, fingers, contacts, mode) and the mode's projection of v_d per (pose, contacts, mode, v_d); and
    that remembers its geometry: the contacts and the depth answers per pose, the swept bounds per motion. The same
    answers as World's; the simplifier, whose aims and placements ask the same ones again, uses it."""

    _forces: dict = field(default_factory=dict, init=False, repr=False)
    _twists: dict = field(default_factory=dict, init=False, repr=False)
    _geometry: dict = field(default_factory=dict, init=False, repr=False)

    def contacts(self, q: ArrayLike) -> Contacts:
        return self._remembered(("contacts", _bytes(q)), super().contacts, q)

    def penetrates(self, q: ArrayLike, limit: float) -> bool:
        return self._remembered(("penetrates", _bytes(q), limit), super().penetrates, q, limit)

    def swept_penetration(self, q: ArrayLike, xi: ArrayLike, arcs: bool = True, within: float = -math.inf) -> float:
        return self._remembered(("swept", _bytes(q), _bytes(xi), arcs, within), super().swept_penetration, q, xi,
                                arcs, within)

    def _remembered(self, key: tuple, answer: Callable, *args):
        """answer(*args), computed once per key."""
        if key not in self._geometry:
            self._geometry[key] = answer(*args)
        return self._geometry[key]

    def solve(self, q: ArrayLike, fingers: Sequence[Finger], contacts: Contacts, modes: Sequence[Mode],
              v_desired: ArrayLike) -> Solution:
        if not self.physics.plane.separable:
            return super().solve(q, fingers, contacts, modes, v_desired)
        forces = self.balance(q, fingers, contacts, modes)
        if forces is None:
            return INFEASIBLE
        v = self.mode_velocity(q, contacts, modes, v_desired)
        return INFEASIBLE if v is None else Solution(True, v, *forces)

    def balance(self, q: ArrayLike, fingers: Sequence[Finger], contacts: Contacts, modes: Sequence[Mode]
                ) -> tuple[np.ndarray, np.ndarray] | None:
        key = (_bytes(q), tuple(fingers), _bytes(contacts.points), _bytes(contacts.normals), tuple(modes))
        if key not in self._forces:
            self._forces[key] = super().balance(q, fingers, contacts, modes)
        return self._forces[key]

    def mode_velocity(self, q: ArrayLike, contacts: Contacts, modes: Sequence[Mode], v_desired: ArrayLike
                      ) -> np.ndarray | None:
        key = (_bytes(q), _bytes(contacts.points), _bytes(contacts.normals), _bytes(contacts.distances),
               tuple(modes), _bytes(v_desired))
        if key not in self._twists:
            self._twists[key] = super().mode_velocity(q, contacts, modes, v_desired)
        return self._twists[key]


def _bytes(values: ArrayLike) -> bytes:
    """The float64 bytes of an array or sequence: a key for exact equality."""
    return np.asarray(values, dtype=float).tobytes()


@dataclass(frozen=True, eq=False)
class Segment:
    """A dense forward-integration path: motion k goes from poses[k] to poses[k + 1] with solutions[k]."""

    poses: np.ndarray                    # (N + 1, 3)
    contacts: tuple[Contacts, ...]       # N: the contacts at poses[k] the motion k used
    modes: tuple[tuple[Mode, ...], ...]  # N: their modes
    solutions: tuple[Solution, ...]      # N: velocities and forces of motion k
    end_contacts: Contacts               # the contacts at poses[-1]
    stop: Stop

    @property
    def moved(self) -> bool:
        """True when the segment has at least one motion step."""
        return len(self.solutions) > 0


def desired_twist(q: ArrayLike, q_target: ArrayLike) -> np.ndarray:
    """The body twist from q toward q_target turning by theta_target - theta, unwrapped (the caller picks the
    direction of rotation): the twist coordinates log(q^-1 q_target) up to a half turn; beyond it, where the screw
    motion's translation grows without bound (V(w)^-1 near w = 2 pi), the original code's (R(theta)^T dp, dtheta)."""
    turn = float(q_target[2] - q[2])
    if abs(turn) <= math.pi:
        return se2.body_twist(q, q_target, wrap=False)
    x, y, theta = se2.floats(q)
    x_target, y_target, _ = se2.floats(q_target)
    ((dx, dy),) = se2.rotate(-theta, [(x_target - x, y_target - y)])
    return np.array([dx, dy, turn])


def _length(xi: np.ndarray) -> float:
    """The Euclidean length of a twist (vx, vy, omega)."""
    return math.hypot(*xi.tolist())


def shortened(xi: np.ndarray, h: float) -> np.ndarray:
    """xi, scaled down to Euclidean length h in (vx, vy, omega) if longer."""
    norm = _length(xi)
    return xi if norm <= h else xi * (h / norm)


def steered_twist(q: ArrayLike, q_target: ArrayLike, h: float) -> np.ndarray:
    """desired_twist(q, q_target) shortened to length h."""
    return shortened(desired_twist(q, q_target), h)


def match_contacts(old: Contacts, q_old: ArrayLike, new: Contacts, q_new: ArrayLike) -> list[int]:
    """For each new contact the index of the old one it continues, or -1.

    An object-vertex contact moves with the object and keeps its world normal; an environment-vertex contact keeps
    its world point and its normal turns with the object: a new contact continues an old one if either prediction
    lands on it (normals within _MATCH_NORMAL, points within _MATCH_DISTANCE). New contacts take their nearest
    prediction greedily, the closest pair first; each old contact is continued at most once.
    """
    match = [-1] * len(new)
    if len(old) == 0 or len(new) == 0:
        return match
    xo, yo, to = se2.floats(q_old)
    xn, yn, tn = se2.floats(q_new)
    points, normals = old.points.tolist(), old.normals.tolist()
    moved = se2.to_world((xn, yn, tn - to), [(px - xo, py - yo) for px, py in points])
    turned = se2.rotate(tn - to, normals)
    predictions = [((m, n), (p, t)) for m, n, p, t in zip(moved, normals, points, turned)]
    best = []
    for (px, py), (nx, ny) in zip(new.points.tolist(), new.normals.tolist()):
        gaps = []
        for pair in predictions:
            least = math.inf
            for (ox, oy), (mx, my) in pair:
                if nx * mx + ny * my > 1.0 - _MATCH_NORMAL:
                    gap = math.hypot(px - ox, py - oy)
                    if gap < _MATCH_DISTANCE and gap < least:
                        least = gap
            gaps.append(least)
        best.append(gaps)
    taken = set()
    for i in sorted(range(len(new)), key=[min(gaps) for gaps in best].__getitem__):
        least = math.inf
        for j, gap in enumerate(best[i]):
            if gap < least and j not in taken:
                least, match[i] = gap, j
        taken.add(match[i])  # -1 when none is free: no old contact's index
    return match


def _furthest(q: np.ndarray, v: np.ndarray, ok: Callable[[np.ndarray], bool]) -> np.ndarray | None:
    """The pose q * exp(t v), t in (0, 1), furthest along at which ok holds, by bisection (ok holds at t = 0 and not at
    t = 1); None when it fails at once. Cuts a step at a penetration or at the loss of a supporting contact."""
    lo, hi = 0.0, 1.0
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if ok(se2.step(q, mid * v)):
            lo = mid
        else:
            hi = mid
    return se2.step(q, lo * v) if lo > 0.0 else None


def _clear_inside(world: World, q: np.ndarray, xi: np.ndarray) -> bool:
    """Whether the motion q exp(t xi), t in [0, 1], stays within PENETRATION of the obstacles: the swept bound (its
    cheap chord version first), on halves of the motion where it is above, down to parts of LEAF_TRAVEL, where the
    midpoint's depth decides."""
    parts = [(q, xi)]
    while parts:
        p, part = parts.pop()
        if (world.swept_penetration(p, part, arcs=False, within=PENETRATION) <= PENETRATION
                or world.swept_penetration(p, part, within=PENETRATION) <= PENETRATION):
            continue
        half = 0.5 * part
        if world.obj.travel(part) <= LEAF_TRAVEL:
            if world.penetrates(se2.step(p, half), PENETRATION):
                return False
            continue
        parts += [(se2.step(p, half), half), (p, half)]
    return True


def _cut(world: World, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """The pose furthest along q exp(t v) (_furthest) that ends within CUT_PENETRATION of the obstacles by a motion
    clear of them (_clear_inside). Bisection on the end's depth alone, the motion checked once at the answer: the
    same answer as checking both at every halving, as a motion clear to a pose is clear to every pose before it;
    where it is not (a corner passed before the end's contact), bisection on both."""
    def shallow(p: np.ndarray) -> bool:
        return not world.penetrates(p, CUT_PENETRATION)

    end = _furthest(q, v, shallow)
    if end is None or _clear_inside(world, q, se2.body_twist(q, end)):
        return end
    return _furthest(q, v, lambda p: shallow(p) and _clear_inside(world, q, se2.body_twist(q, p)))


def _supported(modes: tuple[Mode, ...], match: list[int]) -> bool:
    """Whether every contact the mode keeps (not separate) is continued by a new one (match_contacts)."""
    separate = Mode.SEPARATE
    return all([m == separate or i in match for i, m in enumerate(modes)])


def _step_solution(world: World, q, fingers: Sequence[Finger], contacts: Contacts, modes: tuple[Mode, ...],
                   remaining: np.ndarray, h: float, reach: float) -> tuple[Solution, float]:
    """Eq. 5 toward the remaining twist r shortened to the length whose answer should be h long, and that length.

    reach predicts |P(r)|, the length of the answer toward the whole of r (exact for the mode's homogeneous
    constraints: |P(v_d)| = |v_d| |P(r)| / |r|), so v_d = r shortened to h |r| / reach, clamped to [h, |r|], should
    give a step of length h (a little less as |P(r)| shrinks: the estimate is a step old; subtracting the step,
    exact for a fixed projection, lengthened the steps along a pivot until its corner lost contact). The plain
    steered twist (length h) answers only h / |r| of |P(r)|: where the mode turns the motion away from r that makes
    ever shorter steps (a geometric tail near the manifold's closest point, or a crawl). If the answer is longer
    than h, the plain steered twist is solved instead."""
    distance = _length(remaining)
    length = max(h, min(distance, h * distance / reach))
    if length > h:
        solution = world.solve(q, fingers, contacts, modes, shortened(remaining, length))
        if solution.feasible and _length(solution.v) <= h:
            return solution, length
    return world.solve(q, fingers, contacts, modes, shortened(remaining, h)), min(distance, h)


def with_fingers(world: World, path: Segment, fingers: Sequence[Finger], first: Solution) -> Segment:
    """forward_integrate's segment with these fingers, in a world that shares paths (World.shares_paths), from the
    segment of the same motion (start, target, mode, stepping) with other fingers that no finger ended (its stop
    neither INFEASIBLE nor FINGER_COLLISION; first: these fingers' solution of the first step). There the twists,
    poses and contacts do not depend on the fingers, which only end the motion: at the first step whose load they
    and the contacts cannot balance (Stop.INFEASIBLE), or whose end they cannot reach clear (Stop.FINGER_COLLISION);
    the steps carry these fingers' forces. At a last pose whose step the path refused these fingers would stop too,
    as the path did or as infeasible: the stop is the path's."""
    poses, solutions = [path.poses[0]], []

    def finish(stop: Stop, k: int, end_contacts: Contacts) -> Segment:
        return Segment(np.array(poses), path.contacts[:k], path.modes[:k], tuple(solutions), end_contacts, stop)

    for k, (q, contacts, modes, motion) in enumerate(zip(path.poses, path.contacts, path.modes, path.solutions)):
        if k == 0:
            solution = first
        else:
            forces = world.balance(q, fingers, contacts, modes)
            if forces is None:
                return finish(Stop.INFEASIBLE, k, contacts)
            solution = Solution(True, motion.v, *forces)
        if not fingers_ok(world.problem, world.env, fingers, path.poses[k + 1]):
            return finish(Stop.FINGER_COLLISION, k, contacts)
        poses.append(path.poses[k + 1])
        solutions.append(solution)
    return finish(path.stop, len(solutions), path.end_contacts)


def _never() -> bool:
    """The default should_stop: integrate until another event ends the path."""
    return False


@dataclass(frozen=True)
class Stepping:
    """How forward_integrate steps: answers about h long, at most max_steps of them, should_stop() polled before
    each; a twist whose cosine with the mode's motion is below min_tracking ends the path (-1: never); with
    until_closest, so does a step that would end no nearer q_target than it starts (Stop.RECEDING: the path ends at
    its closest approach)."""

    h: float = 0.2
    max_steps: int = 50
    min_tracking: float = -1.0
    should_stop: Callable[[], bool] = _never
    until_closest: bool = False


def forward_integrate(world: World, q_start: ArrayLike, q_target: ArrayLike, fingers: Sequence[Finger],
                      contacts: Contacts, modes: Sequence[Mode], stepping: Stepping = Stepping(),
                      first: Solution | None = None) -> Segment:
    """FORWARD-INTEGRATE(q_start, q_target, fingers, mode): the dense path and the reason it ended. `first`, when
    given, is the caller's solution of the first step's QP (the steered twist toward q_target at q_start), already
    checked by the caller. A step whose twist no longer follows the mode's motion (World.follows_mode with
    stepping.min_tracking) ends the path before it, as the fingers pushing the object astray."""
    h = stepping.h
    q = np.asarray(q_start, dtype=float)
    modes = tuple(modes)
    poses, used_contacts, used_modes, solutions = [q], [], [], []

    def finish(stop: Stop, end_contacts: Contacts) -> Segment:
        return Segment(np.array(poses), tuple(used_contacts), tuple(used_modes), tuple(solutions), end_contacts,
                       stop)

    reach = math.inf
    for _ in range(stepping.max_steps):
        if stepping.should_stop():
            return finish(Stop.INTERRUPTED, contacts)
        remaining = desired_twist(q, q_target)
        distance = _length(remaining)
        if distance < REACHED_DISTANCE:
            return finish(Stop.REACHED, contacts)
        checked = first is not None
        if first is None:
            solution, steered = _step_solution(world, q, fingers, contacts, modes, remaining, h, reach)
        else:
            solution, steered, first = first, min(distance, h), None
        if not solution.feasible:
            return finish(Stop.INFEASIBLE, contacts)
        speed = _length(solution.v)
        reach = speed * distance / steered
        if speed < ZERO_VELOCITY:
            return finish(Stop.ZERO_VELOCITY, contacts)
        if speed > h + 2.0 * CONTACT_DISTANCE:
            return finish(Stop.INFEASIBLE, contacts)
        if not checked and not world.follows_mode(q, contacts, modes, shortened(remaining, steered), solution.v,
                                                  stepping.min_tracking):
            return finish(Stop.ASTRAY, contacts)
        q_next = se2.step(q, solution.v)
        if stepping.until_closest and _length(desired_twist(q_next, q_target)) >= distance:
            return finish(Stop.RECEDING, contacts)
        stop = None
        if world.penetrates(q_next, PENETRATION) or not _clear_inside(world, q, solution.v):
            q_next = _cut(world, q, solution.v)
            if q_next is None:
                return finish(Stop.NEW_CONTACT, contacts)
            stop = Stop.NEW_CONTACT
        next_contacts = world.contacts(q_next)
        match = match_contacts(contacts, q, next_contacts, q_next)
        if not _supported(modes, match):
            q_next = _furthest(q, se2.body_twist(q, q_next),
                               lambda p: _supported(modes, match_contacts(contacts, q, world.contacts(p), p)))
            if q_next is None:
                return finish(Stop.CONTACT_LOST, contacts)
            next_contacts, stop = world.contacts(q_next), Stop.CONTACT_LOST
        elif stop is None and -1 in match:
            stop = Stop.NEW_CONTACT
        if not fingers_ok(world.problem, world.env, fingers, q_next):
            return finish(Stop.FINGER_COLLISION, contacts)
        poses.append(q_next)
        used_contacts.append(contacts)
        used_modes.append(modes)
        solutions.append(solution)
        if stop is not None:
            return finish(stop, next_contacts)
        modes = tuple([modes[j] for j in match])
        contacts, q = next_contacts, q_next
    return finish(Stop.MAX_STEPS, contacts)
