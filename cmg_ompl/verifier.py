"""An independent plan checker: does a trajectory obey the geometry and quasistatic mechanics of its problem?

It reads only the Problem and the Trajectory (see cmg_ompl.trajectory for the step semantics) and ignores the forces
and contact modes recorded in the file (they appear in failure messages only). Its geometry is its own
(cmg_ompl.verifier_geometry, on shapely): poses, twists and interpolation, penetration depth, environment contacts,
finger clearance and the object's edge normals, computed from the raw vertices of the task, and its own kinematics
(cmg_ompl.verifier_motion: interpolation samples, contact velocities, the modes they imply); none of the planner's
se2, polygons (beyond the vertices), contacts, mechanics QP, integration or search code runs in a check. It shares
with the planner: the task parser (Problem: vertices, friction, fingers, goal ellipse, bounds), the constants of
mechanics.Physics (weight, friction coefficients, finger force limit, the limit surface's f_max and m_max), the
equilibrium LP (cmg_ompl.equilibrium: balance_residual, load_wrench, slack), which the search's goal test and task
validation also call, so that a plan the planner calls solved rests at its end by the verifier's own measure, the
Mode vocabulary and the tolerances (docs/design.md, "What the verifier shares").

Checks, each failure named by a stable code:

- ``problem``: the trajectory names this problem.
- ``start``: the first pose is the problem's start within SAME_POSE (per coordinate, angles wrapped).
- ``goal``: a plan marked solved ends inside the goal ellipse (Problem.in_goal). An unsolved plan, the path to the
  node closest to the goal, is checked in every other respect: valid, it is executable but stops short of the goal
  (Report.complete is False).
- ``penetration``: every pose penetrates the obstacles by at most tolerances.PENETRATION (verifier_geometry.penetration:
  per obstacle the minimum translation distance, the largest over obstacles).
- ``jump``: consecutive poses are one integration step apart: the body twist xi = log(q_k^-1 q_k+1) has Euclidean
  length |xi| <= max_step = h + STEP_SLACK, where h is the plan's own step length (Trajectory.step_length, the
  default h when the file does not say): the planner's steered twist has length h, plus the QP's depth correction
  of at most a few CONTACT_DISTANCE. A jump is not checked further.
- ``interpolation``: along the constant-twist motion q_k exp(t xi), t in (0, 1), the penetration stays at most
  tolerances.PENETRATION_INTERPOLATED. The motion's eq. 8 length (w_r = 1) is L = |(vx, vy)| + |omega|; it is
  sampled at t = i / n, i = 1 .. n - 1, with n = max(MIN_INTERPOLATION_SAMPLES + 1, ceil(L / INTERPOLATION_SPACING)):
  at least 4 interior samples, at most 0.01 of eq. 8 length apart (a point at distance r from the object's origin
  moves at most 0.01 max(1, r) between samples).
- Fingers, at every step: ``finger-count`` at most fingers.count of them; ``finger-index`` each index in
  [0, count) and none twice; ``finger-boundary`` the point lies within FINGER_ON_EDGE of an object edge;
  ``finger-edge`` one of those edges is allowed (not forbidden); ``finger-normal`` the normal equals the inward
  normal of such an allowed edge within FINGER_ON_EDGE; ``finger-workspace`` the world point lies in the finger's
  workspace box (within GEOMETRY_EPS); ``finger-clearance`` the finger square is clear of the environment
  (verifier_geometry.square_clear).
- ``finger-moved``: between two steps with different poses the fingers (index, point, normal) are the same, within
  SAME_POSE per coordinate: fingers stay fixed on the moving object.
- ``start-equilibrium`` and ``final-equilibrium``: the object rests at the first and at the last pose: the fingers
  of that step and every environment contact detected there, all sticking, balance the load at rest
  (equilibrium.balance_residual: gravity in the vertical plane; on the table the zero wrench, so any pose rests).
- ``at-rest``: a solved plan whose goal says ``at_rest`` ends held by the environment alone, as if the fingers let
  go: the same balance at the last pose with no fingers.
- ``relocation-equilibrium``: at a relocation (the same pose, different fingers) the fingers that stay (the same
  index, point and normal in both steps) and every environment contact detected at the pose, all sticking, hold
  the object: vertical plane, they balance gravity; tabletop, the table can hold any wrench inside its limit
  surface, in particular the zero wrench of forces all zero, so a tabletop relocation always holds.
- ``penetrating-motion`` and ``quasistatic``: every motion step (below).

The motion k -> k + 1 with twist xi. The contacts detected at q_k (verifier_geometry.contacts, object frame: point
p, inward normal n, signed distance d) behave as the motion says. The object's material point at p moves with
u = (vx - omega p_y, vy + omega p_x), normal velocity vn = u . n, tangential vt = u . t, t = (n_y, -n_x). With the
velocity tolerance tol = VELOCITY_ABSOLUTE + VELOCITY_RELATIVE |xi| (1e-5 covers the planner QP's residual on its
mode equalities; 1e-3 of the step is far below a real slide):

- separating if vn > max(0, -d) + tol: it moves away faster than correcting a penetration of depth -d needs, and so
  carries no force;
- otherwise in contact: sticking if |vt| <= tol, sliding right if vt > tol, left if vt < -tol.

The ambiguous cases resolve permissively: a contact the plan meant to separate but which barely moves away (vn
within tol, or gap-closing vn = -d) may carry force, and a barely sliding one is sticking, whose friction cone
contains both of its sliding edges. Force is still only allowed where the geometry says contact and the motion does
not separate it. A contact moving into the environment, vn < -max(d, 0) - tol (deeper than its gap, or deeper into
a penetration), is a ``penetrating-motion`` failure.

Then a linear program (equilibrium.balance_residual) asks for forces: fingers in their friction cones (mu_finger,
0 <= f_n <= finger_fn_max), sticking contacts in their cones (mu_env), sliding ones on the cone's edge against the
slip (sliding right: f_t = -mu_env f_n), separating ones none, supplying the wrench (body frame, about the object's
origin) that the load asks for: vertical, R(theta)^T (0, weight) against gravity; tabletop, the limit-surface wrench
A^-1 xi / sqrt(xi^T A^-1 xi), A = diag(1/f_max^2, 1/f_max^2, 1/m_max^2), f_max = ls_force, m_max = ls_moment. The
step passes when the best forces leave a wrench residual (max norm) of at most equilibrium.slack: EQUILIBRIUM_SLACK
(1 + weight).
The fingers of motion k are those of step k.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import verifier_geometry
from .equilibrium import balance_residual, load_wrench, slack
from .mechanics import Physics
from .modes import Mode
from .problem import Problem
from .settings import Settings
from .tolerances import GEOMETRY_EPS, PENETRATION, PENETRATION_INTERPOLATED
from .trajectory import Step, Trajectory
from .verifier_motion import contact_velocities, infer_modes, interpolation_times, velocity_tolerance

STEP_SLACK = 0.05
"""What the body twist between consecutive poses may exceed the step length h by: the QP's depth correction."""

SAME_POSE = 1e-9
"""Two poses (per coordinate, angles wrapped) or finger placements (per coordinate) closer than this are the same."""

FINGER_ON_EDGE = 1e-6
"""A finger point this close to an edge is on it; its normal this close (Euclidean) to the edge's is that normal."""

SUMMARY_LINES = 20
"""Failures listed by Report.summary before the rest are only counted."""


@dataclass(frozen=True)
class Failure:
    """A broken check: the step (None for the plan as a whole), the check's code and the reason with numbers."""

    step: int | None
    check: str
    reason: str

    def __str__(self) -> str:
        where = "plan" if self.step is None else f"step {self.step}"
        return f"{where}: {self.check}: {self.reason}"


@dataclass(frozen=True)
class Report:
    """The verdict on a plan: valid when no check failed; complete when it is valid and reaches the goal (solved).
    A valid unsolved plan is executable but stops short of the goal."""

    problem: str
    solved: bool
    valid: bool
    failures: tuple[Failure, ...]
    steps_checked: int

    @property
    def complete(self) -> bool:
        """Valid and solved: the plan can be executed and ends in the goal."""
        return self.valid and self.solved

    @property
    def verdict(self) -> str:
        """One phrase: "VALID", "valid, but it stops short of the goal", or "INVALID, n failure(s)"."""
        if not self.valid:
            return f"INVALID, {len(self.failures)} failure(s)"
        return "VALID" if self.solved else "valid, but it stops short of the goal"

    def summary(self) -> str:
        """A readable multi-line account: the verdict, the failures counted by check, the first failures."""
        kind = "solved plan" if self.solved else "unsolved plan (path to the closest node)"
        lines = [f"{self.problem}: {kind}, {self.steps_checked} steps checked: {self.verdict}"]
        if self.failures:
            counts = Counter(f.check for f in self.failures)
            lines.append("  by check: " + ", ".join(f"{check} {n}" for check, n in counts.items()))
            lines.extend(f"  {failure}" for failure in self.failures[:SUMMARY_LINES])
            if len(self.failures) > SUMMARY_LINES:
                lines.append(f"  ... and {len(self.failures) - SUMMARY_LINES} more")
        return "\n".join(lines)


def max_step(trajectory: Trajectory) -> float:
    """The bound on the body twist between consecutive steps of this plan: its step length h + STEP_SLACK."""
    return (Settings().h if trajectory.step_length is None else trajectory.step_length) + STEP_SLACK


def verify(problem: Problem, trajectory: Trajectory) -> Report:
    """Check every step and every transition of the trajectory against the problem (module docstring)."""
    steps = trajectory.steps
    failures = check_plan(problem, trajectory) + check_steps(problem, steps, 0, len(steps), max_step(trajectory))
    failures.sort(key=lambda f: -1 if f.step is None else f.step)
    return Report(problem=trajectory.problem, solved=trajectory.solved, valid=not failures,
                  failures=tuple(failures), steps_checked=len(steps))


def check_plan(problem: Problem, trajectory: Trajectory) -> list[Failure]:
    """The checks of the plan as a whole, without those of each step: its problem, its start and goal, and the
    object's rest at both ends."""
    return _check_plan(problem, trajectory) + _check_ends(problem, Physics.from_problem(problem), trajectory)


def check_steps(problem: Problem, steps: Sequence[Step], first: int, stop: int, max_step: float) -> list[Failure]:
    """The checks of each step k in [first, stop) and of its move to step k + 1 (when there is one): poses,
    fingers, relocations and motions, without the checks of the plan as a whole (start, goal, the ends' rest)."""
    physics = Physics.from_problem(problem)
    failures = []
    for k in range(max(first, 0), min(stop, len(steps))):
        failures.extend(_check_pose(problem, k, steps[k]))
        failures.extend(_check_fingers(problem, k, steps[k]))
        if k + 1 < len(steps):
            failures.extend(_check_transition(problem, physics, k, steps[k], steps[k + 1], max_step))
    return failures


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):.6g}" for v in values) + ")"


def pose_gap(q1: ArrayLike, q2: ArrayLike) -> float:
    """max(|dx|, |dy|, |wrap(dtheta)|)."""
    delta = np.asarray(q2, dtype=float) - np.asarray(q1, dtype=float)
    return float(max(abs(delta[0]), abs(delta[1]), abs(verifier_geometry.wrap(delta[2]))))


def _check_plan(problem: Problem, trajectory: Trajectory) -> list[Failure]:
    """The plan as a whole: its problem, its start and, when solved, its goal."""
    failures = []
    if trajectory.problem != problem.name:
        failures.append(Failure(None, "problem", f"the plan is for {trajectory.problem!r}, not {problem.name!r}"))
    if not trajectory.steps:
        return failures + [Failure(None, "start", "the plan has no steps")]
    first, last = trajectory.steps[0].q, trajectory.steps[-1].q
    gap = pose_gap(first, problem.start)
    if gap > SAME_POSE:
        failures.append(Failure(0, "start", f"the first pose {_fmt(first)} is not the start {_fmt(problem.start)} "
                                            f"(off by {gap:.3g} > {SAME_POSE:g})"))
    if trajectory.solved and not problem.in_goal(last):
        failures.append(Failure(len(trajectory.steps) - 1, "goal",
                                f"the plan is marked solved but its last pose {_fmt(last)} is outside the goal "
                                f"ellipse (goal distance {problem.goal_distance(last):.4g} > 1)"))
    return failures


def _check_pose(problem: Problem, k: int, step: Step) -> list[Failure]:
    depth = verifier_geometry.penetration(problem, step.q)
    if depth > PENETRATION:
        return [Failure(k, "penetration", f"the object at {_fmt(step.q)} penetrates the obstacles by {depth:.4g} "
                                          f"(> {PENETRATION:g})")]
    return []


def _check_fingers(problem: Problem, k: int, step: Step) -> list[Failure]:
    """The count, the indices and each finger's placement, workspace and clearance at one step."""
    spec = problem.fingers
    failures = []
    if len(step.fingers) > spec.count:
        failures.append(Failure(k, "finger-count", f"{len(step.fingers)} fingers, the problem has {spec.count}"))
    seen: set[int] = set()
    for finger in step.fingers:
        if not 0 <= finger.finger < spec.count:
            failures.append(Failure(k, "finger-index", f"finger index {finger.finger} is outside [0, {spec.count})"))
        elif finger.finger in seen:
            failures.append(Failure(k, "finger-index", f"finger {finger.finger} is listed twice"))
        seen.add(finger.finger)
        failures.extend(_check_placement(problem, k, finger.finger, np.array(finger.p), np.array(finger.n)))
    world = verifier_geometry.to_world(step.q, [f.p for f in step.fingers])
    if spec.workspaces is not None:
        for finger, point in zip(step.fingers, world):
            if 0 <= finger.finger < spec.count and not _in_box(point, spec.workspaces[finger.finger]):
                failures.append(Failure(k, "finger-workspace", f"finger {finger.finger} at world {_fmt(point)} is "
                                                               f"outside its workspace "
                                                               f"{_fmt(spec.workspaces[finger.finger])}"))
    clear = verifier_geometry.square_clear(problem, world, spec.size)
    for finger, point, ok in zip(step.fingers, world, clear):
        if not ok:
            failures.append(Failure(k, "finger-clearance", f"finger {finger.finger}'s square of side {spec.size:g} "
                                                           f"at world {_fmt(point)} overlaps an obstacle"))
    return failures


def _in_box(point: np.ndarray, box: tuple[float, float, float, float]) -> bool:
    xmin, ymin, xmax, ymax = box
    return (xmin - GEOMETRY_EPS <= point[0] <= xmax + GEOMETRY_EPS
            and ymin - GEOMETRY_EPS <= point[1] <= ymax + GEOMETRY_EPS)


def edge_distances(vertices: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Distance from point to each polygon edge k (segment from vertex k to vertex k + 1)."""
    starts = np.asarray(vertices, dtype=float)
    vectors = np.roll(starts, -1, axis=0) - starts
    along = np.clip(np.einsum("ij,ij->i", point - starts, vectors) / np.einsum("ij,ij->i", vectors, vectors),
                    0.0, 1.0)
    return np.linalg.norm(point - starts - along[:, None] * vectors, axis=1)


def _check_placement(problem: Problem, k: int, index: int, p: np.ndarray, n: np.ndarray) -> list[Failure]:
    """The finger point on the boundary, on an allowed edge, with that edge's inward normal."""
    distances = edge_distances(problem.obj.vertices, p)
    touched = np.flatnonzero(distances < FINGER_ON_EDGE)
    if not len(touched):
        return [Failure(k, "finger-boundary", f"finger {index} at {_fmt(p)} is {distances.min():.3g} from the "
                                              f"nearest object edge (> {FINGER_ON_EDGE:g})")]
    allowed = [e for e in touched.tolist() if e not in problem.fingers.forbidden_edges]
    if not allowed:
        return [Failure(k, "finger-edge", f"finger {index} at {_fmt(p)} is on forbidden edge(s) "
                                          f"{', '.join(map(str, touched.tolist()))}")]
    inward = verifier_geometry.object_inward_normals(problem)
    errors = [float(np.linalg.norm(n - inward[e])) for e in allowed]
    if min(errors) > FINGER_ON_EDGE:
        best = allowed[int(np.argmin(errors))]
        return [Failure(k, "finger-normal", f"finger {index} has normal {_fmt(n)}, edge {best}'s inward normal is "
                                            f"{_fmt(inward[best])} (off by {min(errors):.3g})")]
    return []


def _placements(step: Step) -> list[tuple[int, np.ndarray]]:
    """The fingers as (index, [px, py, nx, ny]), sorted."""
    return sorted(((f.finger, np.array([*f.p, *f.n])) for f in step.fingers), key=lambda item: item[0])


def _same_placement(a: tuple[int, np.ndarray], b: tuple[int, np.ndarray]) -> bool:
    return a[0] == b[0] and float(np.abs(a[1] - b[1]).max()) <= SAME_POSE


def same_fingers(a: Step, b: Step) -> bool:
    """True when both steps hold the same fingers (index, point, normal) within SAME_POSE."""
    pa, pb = _placements(a), _placements(b)
    return len(pa) == len(pb) and all(_same_placement(x, y) for x, y in zip(pa, pb))


def kept_fingers(a: Step, b: Step) -> tuple[int, ...]:
    """Positions in a.fingers of the fingers that b holds too, at the same index, point and normal."""
    others = _placements(b)
    return tuple(i for i, f in enumerate(a.fingers)
                 if any(_same_placement((f.finger, np.array([*f.p, *f.n])), o) for o in others))


def _check_transition(problem: Problem, physics: Physics, k: int, a: Step, b: Step,
                      max_step: float) -> list[Failure]:
    """The move from step k to step k + 1: a relocation, a jump, or a motion."""
    if pose_gap(a.q, b.q) <= SAME_POSE:
        return [] if same_fingers(a, b) else _check_relocation(problem, physics, k, a, b)
    xi = verifier_geometry.body_twist(a.q, b.q)
    length = float(np.linalg.norm(xi))
    if length > max_step:
        return [Failure(k, "jump", f"poses {_fmt(a.q)} and {_fmt(b.q)} are a twist of length {length:.4g} apart "
                                   f"(> {max_step:g})")]
    failures = _check_interpolation(problem, k, a, b, xi)
    if not same_fingers(a, b):
        failures.append(Failure(k, "finger-moved", f"the fingers change while the object moves to step {k + 1}: "
                                                   f"{_finger_text(a)} -> {_finger_text(b)}"))
    return failures + _check_motion(problem, physics, k, a, xi)


def _finger_text(step: Step) -> str:
    return "[" + ", ".join(f"{f.finger} at {_fmt(f.p)} n {_fmt(f.n)}" for f in step.fingers) + "]"


def _check_interpolation(problem: Problem, k: int, a: Step, b: Step, xi: np.ndarray) -> list[Failure]:
    times = interpolation_times(xi)
    depths = [verifier_geometry.penetration(problem, verifier_geometry.interpolate(a.q, b.q, t)) for t in times]
    worst = int(np.argmax(depths))
    if depths[worst] > PENETRATION_INTERPOLATED:
        return [Failure(k, "interpolation", f"the motion to step {k + 1} penetrates the obstacles by "
                                            f"{depths[worst]:.4g} (> {PENETRATION_INTERPOLATED:g}) at "
                                            f"t = {times[worst]:.3g}")]
    return []


def _finger_arrays(step: Step, positions=None) -> tuple[np.ndarray, np.ndarray]:
    fingers = step.fingers if positions is None else [step.fingers[i] for i in positions]
    return (np.array([f.p for f in fingers], dtype=float).reshape(-1, 2),
            np.array([f.n for f in fingers], dtype=float).reshape(-1, 2))


def _mode_text(modes) -> str:
    counts = Counter(modes)
    return ", ".join(f"{n} {mode}" for mode, n in sorted(counts.items())) or "none"


def _rest_residual(problem: Problem, physics: Physics, q: ArrayLike, finger_points: np.ndarray,
                   finger_normals: np.ndarray) -> float:
    """The best wrench residual of the object at rest at q under these fingers (object frame) and every environment
    contact the verifier's geometry detects there, all sticking, against the load at rest."""
    contacts = verifier_geometry.contacts(problem, q)
    return balance_residual(physics, finger_points, finger_normals, contacts.points, contacts.normals,
                            (Mode.FIXED,) * len(contacts), load_wrench(physics, float(q[2]), None))


def _check_relocation(problem: Problem, physics: Physics, k: int, a: Step, b: Step) -> list[Failure]:
    """The fingers that stay and every detected contact, sticking, hold the object still while the others move."""
    kept = kept_fingers(a, b)
    residual = _rest_residual(problem, physics, a.q, *_finger_arrays(a, kept))
    if residual > slack(physics):
        indices = ", ".join(str(a.fingers[i].finger) for i in kept) or "none"
        return [Failure(k, "relocation-equilibrium", f"while fingers relocate, the fingers that stay (index {indices}) "
                                                     f"and the sticking environment contacts cannot hold the object: "
                                                     f"best wrench residual {residual:.4g} (> {slack(physics):.3g})")]
    return []


def _check_ends(problem: Problem, physics: Physics, trajectory: Trajectory) -> list[Failure]:
    """The object rests at the first and the last pose under that step's fingers and the sticking environment
    contacts; a solved plan whose goal says at_rest, under the environment alone at the last pose."""
    steps = trajectory.steps
    if not steps:
        return []
    last = len(steps) - 1
    ends = [(0, "start-equilibrium", "first", steps[0], True), (last, "final-equilibrium", "last", steps[-1], True)]
    if trajectory.solved and problem.goal_at_rest:
        ends.append((last, "at-rest", "last", steps[-1], False))
    failures = []
    for k, check, which, step, with_fingers in ends:
        points, normals = _finger_arrays(step) if with_fingers else (np.zeros((0, 2)), np.zeros((0, 2)))
        residual = _rest_residual(problem, physics, step.q, points, normals)
        if residual > slack(physics):
            holders = f"its {len(step.fingers)} finger(s) and" if with_fingers else "the fingers let go:"
            failures.append(Failure(k, check, f"the object is not in static equilibrium at the {which} pose "
                                              f"{_fmt(step.q)}: {holders} the sticking environment contacts leave a "
                                              f"best wrench residual of {residual:.4g} (> {slack(physics):.3g})"))
    return failures


def _check_motion(problem: Problem, physics: Physics, k: int, step: Step, xi: np.ndarray) -> list[Failure]:
    """The contacts at step k behave as the twist says, and forces exist for that behaviour (module docstring)."""
    q = np.asarray(step.q, dtype=float)
    contacts = verifier_geometry.contacts(problem, q)
    env_points, env_normals = contacts.points, contacts.normals
    vn, vt = contact_velocities(env_points, env_normals, xi)
    tol = velocity_tolerance(xi)
    failures = []
    bounds = -np.maximum(contacts.distances, 0.0) - tol
    for i in np.flatnonzero(vn < bounds).tolist():
        failures.append(Failure(k, "penetrating-motion",
                                f"the contact at object point {_fmt(env_points[i])} (normal "
                                f"{_fmt(env_normals[i])}, distance {contacts.distances[i]:.3g}) moves into the "
                                f"environment at vn = {vn[i]:.3g}, below -max(d, 0) - tol = {bounds[i]:.3g}"))
    modes = infer_modes(vn, vt, contacts.distances, tol)
    points, normals = _finger_arrays(step)
    wrench = load_wrench(physics, float(q[2]), xi)
    residual = balance_residual(physics, points, normals, env_points, env_normals, modes, wrench)
    if residual > slack(physics):
        listed = f"; the plan lists {_mode_text(c.mode for c in step.env_contacts)}" if step.env_contacts else ""
        failures.append(Failure(k, "quasistatic",
                                f"no forces of {len(step.fingers)} finger(s) and the environment contacts "
                                f"({_mode_text(modes)}{listed}) produce the motion {_fmt(xi)}: best wrench residual "
                                f"{residual:.4g} (> {slack(physics):.3g})"))
    return failures
