"""A quasistatic motion validator that lets OMPL's own planners (RRT, RRTConnect, KPIECE1, RRTstar, ...) plan the
same manipulation tasks as CMGPlanner, as baselines.

What a baseline is allowed, exactly:

- the same SimpleSetup as CMGPlanner (`make_setup`): the same SE(2) space and bounds, the same state validity
  checker (penetration <= tolerances.PENETRATION, theta in the task's range), the same goal ellipse and start;
- each motion is a straight SE(2) motion between two states: the constant body twist q1 exp(t xi), t in [0, 1],
  rotating the short way (the verifier's interpolation; OMPL's own SE(2) interpolation only places the states).
  `QuasistaticMotionValidator.checkMotion` accepts it only if, at poses interpolated so that no sub-step is longer
  than RESOLUTION = 0.1 in the eq. 8 metric ||dxy|| + w_r |dtheta| (at least one sub-step; CMGPlanner's
  integration step is h = 0.2):
  1. every pose passes the state validity checker (so the object is penetration-free, <= 0.01), and
  2. some finger placement carries the whole motion: PLACEMENTS = 8 placements of all the task's fingers are
     drawn with `fingers.FingerSampler` (uniform by length over the allowed edges; a finger may carry no force)
     from a numpy Generator seeded by (seed, s1, s2), so the answer depends on the motion alone; a placement is
     kept only if `fingers_ok` holds (finger squares clear of the environment, workspaces) at every pose. The
     fingers stay fixed on the object along the motion. For each sub-step from q_k to q_k+1 with body twist
     xi_k = se2.body_twist(q_k, q_k+1), some contact mode from `enumerate_modes` of the environment contacts at q_k
     (in the object frame) must make the quasistatic QP `closest_feasible_velocity` (v_desired = xi_k, the fingers
     sticking under their friction cones and force limits, gravity or the table's limit surface) feasible with
     |v - xi_k| <= VELOCITY_ABS_TOL + VELOCITY_REL_TOL |xi_k| = 1e-3 + 0.05 |xi_k|;
- fingers may be re-placed freely between motions: a relocation costs nothing and needs no check that the object
  is held while the fingers move. This is generous: CMGPlanner must find a relocation that keeps the object in
  equilibrium and counts it.

CMGPlanner ignores the motion validator: it integrates the physics itself and checks every step.

OMPL's built-in motion counters do not increment for a Python validator, so this one counts its own
(`valid_motions`, `invalid_motions`). It also remembers the placement that carried each accepted motion (`carriers`,
keyed by the motion's two poses), so that `baseline_trajectory` can turn a baseline's path into a
`cmg_ompl.trajectory.Trajectory` for `cmg_ompl.verify`: the verifier, not the validator, then judges the plan,
including the free relocations.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from ompl import base as ob
from ompl import geometric as og

from . import se2
from .contacts import Contacts, LocalContacts, Pair
from .fingers import Finger, FingerSampler, finger_pairs, fingers_ok
from .mechanics import Physics, Solution, closest_feasible_velocity
from .modes import Mode, enumerate_modes
from .problem import Problem
from .qp import DEFAULT_SOLVER
from .settings import Settings
from .setup import make_setup, pose_of, set_pose
from .trajectory import Step, Trajectory, contacts_at, fingers_at

PLACEMENTS = 8
"""Finger placements sampled per motion (K)."""

RESOLUTION = 0.1
"""Longest sub-step of a checked motion in the eq. 8 metric (half CMGPlanner's step h = 0.2)."""

VELOCITY_ABS_TOL = 1e-3
VELOCITY_REL_TOL = 0.05
"""A sub-step is feasible when the QP's twist v is within VELOCITY_ABS_TOL + VELOCITY_REL_TOL |xi| of the twist xi."""

PENETRATING = "penetration"
"""Rejection reason: an interpolated pose fails the state validity checker."""

NOT_QUASISTATIC = "quasistatic"
"""Rejection reason: no sampled finger placement makes every sub-step quasistatically feasible."""

class Motion(NamedTuple):
    """A motion's key in `QuasistaticMotionValidator.carriers`: the poses (x, y, theta) of its two states, as OMPL
    passed them."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]


class QuasistaticMotionValidator(ob.MotionValidator):
    """Accepts a straight SE(2) motion when it is penetration-free and quasistatically feasible for one of
    `placements` sampled finger placements, fixed along it (module docstring).

    `carriers` maps each accepted motion to the placement that carried it (the first of the sampled ones that does).
    Poses are checked with the validity checker `si` has at construction. The validator keeps no reference to
    `si` itself (nor a state allocated by it): `si` owns the validator, and that cycle, invisible to Python's
    garbage collector, would make nanobind report leaks at exit.
    """

    def __init__(self, si, problem: Problem, *, w_r: float = Settings.w_r, placements: int = PLACEMENTS,
                 resolution: float = RESOLUTION, seed: int = 0, solver: str = DEFAULT_SOLVER):
        super().__init__(si)
        self.validity_checker = si.getStateValidityChecker()
        self.problem = problem
        self.sampler = FingerSampler(problem)
        self.physics = Physics.from_problem(problem)
        self.w_r = w_r
        self.placements = placements
        self.resolution = resolution
        self.seed = seed
        self.solver = solver
        self.valid_motions = 0
        self.invalid_motions = 0
        self.carriers: dict[Motion, tuple[Finger, ...]] = {}
        self._scratch = si.getStateSpace().allocState()

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:
        """OMPL's motion check: True when some placement carries the motion (`judge`); counts the answer."""
        valid = self.carrier(pose_of(s1), pose_of(s2)) is not None
        if valid:
            self.valid_motions += 1
        else:
            self.invalid_motions += 1
        return valid

    def reset(self) -> None:
        """Zero the valid/invalid motion counters and forget the carriers."""
        self.valid_motions = 0
        self.invalid_motions = 0
        self.carriers.clear()

    def rejection(self, q1: ArrayLike, q2: ArrayLike) -> str | None:
        """Why the motion from pose q1 to q2 is invalid (PENETRATING or NOT_QUASISTATIC), or None if it is valid."""
        return self.judge(q1, q2)[0]

    def carrier(self, q1: ArrayLike, q2: ArrayLike) -> tuple[Finger, ...] | None:
        """The placement that carries the motion from pose q1 to q2 (remembered in `carriers` once accepted), or
        None when the motion is invalid. Not counted."""
        key = motion_key(q1, q2)
        if key not in self.carriers:
            reason, fingers = self.judge(q1, q2)
            if reason is not None:
                return None
            self.carriers[key] = fingers
        return self.carriers[key]

    def judge(self, q1: ArrayLike, q2: ArrayLike) -> tuple[str | None, tuple[Finger, ...] | None]:
        """(None, the first sampled placement that carries the motion from q1 to q2) when it is valid, else
        (PENETRATING or NOT_QUASISTATIC, None)."""
        poses = self.interpolated(q1, q2)
        if not all(self._valid_pose(q) for q in poses):
            return PENETRATING, None
        steps = self.sub_steps(poses)
        rng = np.random.default_rng(_motion_seed(self.seed, q1, q2))
        indices = range(self.problem.fingers.count)
        for _ in range(self.placements):
            fingers = self.sampler.sample(rng, indices)
            if self._carries(fingers, poses, steps):
                return None, fingers
        return NOT_QUASISTATIC, None

    def sub_steps(self, poses: list[np.ndarray]) -> list[_SubStep]:
        """The sub-steps between consecutive poses."""
        return [_SubStep(self, a, b) for a, b in zip(poses, poses[1:])]

    def interpolated(self, q1: ArrayLike, q2: ArrayLike) -> list[np.ndarray]:
        """The poses q1 exp(t xi), t = k / n, k = 0..n, xi = body_twist(q1, q2): n is the twist's arc length
        |(vx, vy)| + w_r |omega| over the resolution, rounded up, which bounds every sub-step's eq. 8 length."""
        q1, q2 = np.asarray(q1, dtype=float), np.asarray(q2, dtype=float)
        xi = se2.body_twist(q1, q2)
        length = math.hypot(xi[0], xi[1]) + self.w_r * abs(xi[2])
        n = max(1, math.ceil(length / self.resolution))
        return [q1] + [se2.interpolate(q1, q2, k / n) for k in range(1, n)] + [q2]

    def _valid_pose(self, q: np.ndarray) -> bool:
        set_pose(self._scratch, q)
        return bool(self.validity_checker.isValid(self._scratch))

    def _carries(self, fingers: tuple[Finger, ...], poses: list[np.ndarray], steps: list[_SubStep]) -> bool:
        """Whether the placement is clear at every pose and admits a quasistatic mode at every sub-step."""
        env = self.problem.environment
        if not all(fingers_ok(self.problem, env, fingers, q) for q in poses):
            return False
        pairs = finger_pairs(fingers)
        return all(step.carry(pairs) is not None for step in steps)


class _SubStep:
    """One sub-step q -> q_next of a checked motion: its twist, and its contacts (world and object frame) and modes,
    computed on demand."""

    def __init__(self, validator: QuasistaticMotionValidator, q: np.ndarray, q_next: np.ndarray):
        self.validator = validator
        self.q = q
        self.twist = se2.body_twist(q, q_next)
        self.tolerance = VELOCITY_ABS_TOL + VELOCITY_REL_TOL * float(np.linalg.norm(self.twist))
        self.world_contacts: Contacts | None = None
        self._contacts: LocalContacts | None = None
        self._modes: list[tuple[Mode, ...]] | None = None

    def carry(self, fingers: list[Pair]) -> tuple[tuple[Mode, ...], Solution] | None:
        """The first contact mode (with its QP solution) that lets these fingers move the object by the sub-step's
        twist, None if there is none."""
        if self._modes is None:
            problem = self.validator.problem
            self.world_contacts = problem.environment.contacts(problem.obj, self.q)
            self._contacts = self.world_contacts.in_object_frame(self.q)
            self._modes = enumerate_modes(self._contacts.points, self._contacts.normals)
        c = self._contacts
        for mode in self._modes:
            solution = closest_feasible_velocity(self.validator.physics, float(self.q[2]), fingers, c, mode,
                                                 self.twist, solver=self.validator.solver)
            if solution.feasible and np.linalg.norm(solution.v - self.twist) <= self.tolerance:
                return mode, solution
        return None


def motion_key(q1: ArrayLike, q2: ArrayLike) -> Motion:
    """The key of the motion from pose q1 to q2 in `QuasistaticMotionValidator.carriers`."""
    return Motion(tuple(float(x) for x in q1), tuple(float(x) for x in q2))


def _motion_seed(seed: int, q1, q2) -> list[int]:
    """Entropy for the placements of one motion: the seed and the bit patterns of both poses."""
    bits = np.concatenate([np.asarray(q1, dtype=np.float64), np.asarray(q2, dtype=np.float64)]).view(np.uint64)
    return [seed, *(int(b) for b in bits)]


def make_baseline_setup(problem: Problem, seed: int = 0) -> og.SimpleSetup:
    """`make_setup(problem, seed=seed)` with a QuasistaticMotionValidator (seeded by `seed`) as motion validator.

    The validator is `ss.getSpaceInformation().getMotionValidator()`: OMPL holds it through a shared_ptr, which
    keeps the Python object (and its counters) alive as long as the setup.
    """
    ss = make_setup(problem, seed=seed)
    si = ss.getSpaceInformation()
    si.setMotionValidator(QuasistaticMotionValidator(si, problem, seed=seed))
    return ss


def path_poses(path: og.PathGeometric) -> list[np.ndarray]:
    """The poses of the path's states, copied (its states are borrowed views)."""
    return [pose_of(path.getState(i)) for i in range(path.getStateCount())]


def baseline_trajectory(validator: QuasistaticMotionValidator, poses: list[np.ndarray], *, solved: bool,
                        seed: int = 0, planning_time_s: float = 0.0, tree_nodes: int = 0) -> Trajectory:
    """A baseline's path through `poses` as the validator accepted it, for cmg_ompl.verify.

    Each motion q_i -> q_i+1 becomes the steps at its interpolated poses q_i exp(k/n xi), k = 0..n-1
    (`interpolated`), with the placement that carried it (`carrier`) fixed on the object and, per sub-step, the
    environment contacts with the mode and forces of the first feasible QP. Where consecutive motions have different
    placements, the fingers relocate at q_i+1: a step with the old placement, then the next motion's first step with
    the new one, at the same pose. The last step holds the last placement. Relocation and last steps carry zero
    forces and sticking contacts: the validator computes no holding forces. A motion that no placement carries
    (one the planner took unchecked, such as RRT*'s reverse of a checked motion) gets steps without fingers or
    contacts, which the verifier rejects.
    """
    problem = validator.problem
    steps: list[Step] = []
    previous: tuple[Finger, ...] | None = None
    for q1, q2 in zip(poses, poses[1:]):
        fingers = validator.carrier(q1, q2)
        if steps and fingers != previous:
            steps.append(_resting_step(problem, q1, previous))
        steps.extend(_motion_steps(validator, q1, q2, fingers))
        previous = fingers
    steps.append(_resting_step(problem, poses[-1], previous))
    return Trajectory(problem=problem.name, solved=solved, seed=seed, planning_time_s=planning_time_s,
                      steps=tuple(steps), tree_nodes=tree_nodes, path_nodes=len(poses))


def _pose(q) -> tuple[float, float, float]:
    return float(q[0]), float(q[1]), float(q[2])


def _motion_steps(validator: QuasistaticMotionValidator, q1, q2, fingers: tuple[Finger, ...] | None) -> list[Step]:
    """The steps of one motion but its end pose (baseline_trajectory)."""
    poses = validator.interpolated(q1, q2)
    if fingers is None:
        return [Step(_pose(q), (), ()) for q in poses[:-1]]
    pairs = finger_pairs(fingers)
    steps = []
    for sub in validator.sub_steps(poses):
        mode, solution = sub.carry(pairs)
        steps.append(Step(_pose(sub.q), fingers_at(fingers, solution.finger_forces),
                          contacts_at(sub.world_contacts, mode, solution.env_forces)))
    return steps


def _resting_step(problem: Problem, q, fingers: tuple[Finger, ...] | None) -> Step:
    """The object at q with these fingers, its environment contacts sticking, all forces zero."""
    contacts = problem.environment.contacts(problem.obj, q)
    return Step(_pose(q), fingers_at(fingers or (), None), contacts_at(contacts, (Mode.FIXED,) * len(contacts), None))
