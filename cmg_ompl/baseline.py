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
(`valid_motions`, `invalid_motions`).
"""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from . import se2
from .contacts import LocalContacts, Pair
from .fingers import Finger, FingerSampler, finger_pairs, fingers_ok
from .mechanics import Physics, closest_feasible_velocity
from .modes import Mode, enumerate_modes
from .problem import Problem
from .qp import DEFAULT_SOLVER
from .settings import Settings
from .setup import make_setup, pose_of, set_pose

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


class QuasistaticMotionValidator(ob.MotionValidator):
    """Accepts a straight SE(2) motion when it is penetration-free and quasistatically feasible for one of
    `placements` sampled finger placements, fixed along it (module docstring).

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
        self._scratch = si.getStateSpace().allocState()

    def checkMotion(self, s1, s2) -> bool:
        """OMPL's motion check: True when `rejection` finds nothing wrong; counts the answer."""
        valid = self.rejection(pose_of(s1), pose_of(s2)) is None
        if valid:
            self.valid_motions += 1
        else:
            self.invalid_motions += 1
        return valid

    def reset_counts(self) -> None:
        """Zero the valid/invalid motion counters."""
        self.valid_motions = 0
        self.invalid_motions = 0

    def rejection(self, q1, q2) -> str | None:
        """Why the motion from pose q1 to q2 is invalid (PENETRATING or NOT_QUASISTATIC), or None if it is valid."""
        poses = self.interpolated(q1, q2)
        if not all(self._valid_pose(q) for q in poses):
            return PENETRATING
        steps = [_SubStep(self, a, b) for a, b in zip(poses, poses[1:])]
        rng = np.random.default_rng(_motion_seed(self.seed, q1, q2))
        indices = range(self.problem.fingers.count)
        for _ in range(self.placements):
            fingers = self.sampler.sample(rng, indices)
            if self._carries(fingers, poses, steps):
                return None
        return NOT_QUASISTATIC

    def interpolated(self, q1, q2) -> list[np.ndarray]:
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
        return all(step.feasible(pairs) for step in steps)


class _SubStep:
    """One sub-step q -> q_next of a checked motion: its twist, and its contacts and modes, computed on demand."""

    def __init__(self, validator: QuasistaticMotionValidator, q: np.ndarray, q_next: np.ndarray):
        self.validator = validator
        self.q = q
        self.twist = se2.body_twist(q, q_next)
        self.tolerance = VELOCITY_ABS_TOL + VELOCITY_REL_TOL * float(np.linalg.norm(self.twist))
        self._contacts: LocalContacts | None = None
        self._modes: list[tuple[Mode, ...]] | None = None

    def feasible(self, fingers: list[Pair]) -> bool:
        """Whether some contact mode lets these fingers move the object by the sub-step's twist."""
        if self._modes is None:
            problem = self.validator.problem
            self._contacts = problem.environment.contacts(problem.obj, self.q).in_object_frame(self.q)
            self._modes = enumerate_modes(self._contacts.points, self._contacts.normals)
        c = self._contacts
        for mode in self._modes:
            solution = closest_feasible_velocity(self.validator.physics, float(self.q[2]), fingers, c, mode,
                                                 self.twist, solver=self.validator.solver)
            if solution.feasible and np.linalg.norm(solution.v - self.twist) <= self.tolerance:
                return True
        return False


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
