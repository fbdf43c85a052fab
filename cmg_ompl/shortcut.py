"""Contact-aware path simplification: shortcuts under the search's own physics, free of OMPL.

A plan's nodes are its first and last steps and every step whose contact state (touching-contact modes, finger
placements) differs from the step before: where a mode changes or the fingers relocate. From node i, nearest the start
first, the simplifier tries the last node and the next REACH nodes j, furthest first, and integrates once toward j's
pose from i under each of i's enumerated contact modes, with i's fingers kept (the search's CLOSEST-FEASIBLE-VEL) or
else relocated (Search.change_fingers). An attempt reaches j when the integration gets within REACHED_DISTANCE and one
more step under the same mode lands on j's pose exactly, its twist within LANDING of what the mode allows; it reaches
the goal when the search's goal test cuts it (the goal region, the object resting there). Fingers that differ from j's
hand over by a relocation at j, and consecutive relocations merge. Of an attempt's successes the one with the fewest
runs wins (then the fewest relocations, then the earlier mode); it replaces the piece between i and j if the plan gets
no worse in runs, relocations and distinct contact states and better in one of them or in steps, and the verifier passes
its junctions. The result passes the verifier, or the input is returned.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable, Sequence, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .export import motion_steps, relocation_step, rest_step
from .fingers import Finger, finger_on
from .integrate import REACHED_DISTANCE, Segment, Stop, desired_twist, match_contacts
from .mechanics import Solution
from .modes import Mode, enumerate_modes
from .search import Search, turn_targets
from .settings import Settings
from .trajectory import Step, Trajectory
from .tree import Node
from .verifier import check_steps, same_fingers, verify

if TYPE_CHECKING:
    from .problem import Problem

REACH = 4
"""Besides the last node, the shortcuts from node i try the REACH nodes after it: the attempts grow linearly with the
plan's nodes (farther nodes were rarely reached, and trying them all made P7's simplification 15-30 times its
planning time)."""

LANDING = 1e-3
"""The landing step's twist may differ from the exact twist onto j's pose by this much relative to its length (the
verifier's relative velocity tolerance), plus LANDING_ABSOLUTE."""

LANDING_ABSOLUTE = 1e-5
"""The absolute part of the landing tolerance: the verifier's VELOCITY_ABSOLUTE."""

Counts = tuple[int, int, int]
"""(contact_modes_in_path, finger_relocations, distinct_contact_states) of a step list."""


def node_indices(steps: Sequence[Step]) -> list[int]:
    """The first and last step and every step whose contact state (Step.mode_key) differs from the step before."""
    keys = [s.mode_key() for s in steps]
    return [k for k in range(len(steps)) if k in (0, len(steps) - 1) or keys[k] != keys[k - 1]]


def simplify(problem: Problem, trajectory: Trajectory, *, seed: int = 0, time_limit: float | None = None,
             settings: Settings | None = None) -> Trajectory:
    """The trajectory with shortcuts (module docstring) under the search's settings (default Settings()), its
    stats describing the new path, stats.unsimplified the raw one and simplification_time_s the time taken.
    Deterministic for a seed unless time_limit (seconds) cuts it short."""
    started = time.perf_counter()
    deadline = None if time_limit is None else started + time_limit
    settings = replace(settings or Settings(), seed=seed).validated()
    simplifier = Simplifier(problem, trajectory, settings,
                            lambda: deadline is not None and time.perf_counter() > deadline)
    steps = simplifier.run()
    result = simplifier.trajectory(steps)
    if steps != list(trajectory.steps) and not verify(problem, result).valid:
        result = simplifier.trajectory(list(trajectory.steps))
    previous = trajectory.simplification_time_s or 0.0
    return replace(result, simplification_time_s=previous + time.perf_counter() - started)


class Simplifier:
    """Shortcuts over one plan's steps, with a Search on the problem for its physics and its random stream."""

    def __init__(self, problem, trajectory: Trajectory, settings: Settings, should_stop: Callable[[], bool]):
        self.problem = problem
        self.input = trajectory
        self.search = Search(problem, settings)
        self.world = self.search.world
        self.should_stop = should_stop
        self.margins = settings.stability_margin_min is not None or trajectory.min_stability_margin is not None

    def trajectory(self, steps: list[Step]) -> Trajectory:
        """The input trajectory with these steps, its path_nodes their node count, and stats.unsimplified the raw
        path's counts (kept from the input when it was simplified before)."""
        raw = self.input.unsimplified or self.input.path_stats()
        return replace(self.input, steps=tuple(steps), path_nodes=len(node_indices(steps)), unsimplified=raw)

    def counts(self, steps: list[Step]) -> Counts:
        """The counts a shortcut must not worsen."""
        t = replace(self.input, steps=tuple(steps))
        return t.contact_modes_in_path, t.finger_relocations, t.distinct_contact_states

    def run(self) -> list[Step]:
        """Shortcut from each node in turn to the furthest node it reaches: the last one, else one of the REACH
        nodes after it."""
        steps = list(self.input.steps)
        i = 0
        while not self.should_stop():
            later = [k for k in node_indices(steps) if k > i]
            if not later:
                break
            for j in dict.fromkeys([later[-1], *reversed(later[:REACH])]):
                shorter = self.shortcut(steps, i, j)
                if shorter is not None:
                    steps = shorter
                    break
                if self.should_stop():
                    break
            i = next((k for k in node_indices(steps) if k > i), len(steps))
        return steps

    def shortcut(self, steps: list[Step], i: int, j: int) -> list[Step] | None:
        """The steps with the piece from node i to node j replaced by the best attempt that reaches j (for the last
        step of a solved plan: the goal), if that makes the plan better (module docstring); else None."""
        q = np.array(steps[i].q, dtype=float)
        node = Node(q, self.fingers(steps[i]), self.world.contacts(q))
        to_goal = self.input.solved and j == len(steps) - 1
        targets = turn_targets(q, self.problem.goal_for(q) if to_goal else np.array(steps[j].q))
        best, best_counts = None, None
        for mode in enumerate_modes(node.contacts.points, node.contacts.normals):
            if self.should_stop():
                break
            piece = self.attempt(node, mode, targets, steps, j, to_goal)
            if piece is None:
                continue
            candidate = merged_relocations(self, steps[:i] + piece)
            counts = self.counts(candidate)
            if best_counts is None or counts < best_counts:
                best, best_counts = candidate, counts
        if best is None or not self.better(best, steps):
            return None
        return best if self.junctions_valid(best, i, len(best) - (len(steps) - j - 1)) else None

    def better(self, new: list[Step], old: list[Step]) -> bool:
        """No count worse and one better, or all equal and fewer steps."""
        a, b = self.counts(new), self.counts(old)
        return all(x <= y for x, y in zip(a, b)) and (a != b or len(new) < len(old))

    def junctions_valid(self, steps: list[Step], i: int, tail: int) -> bool:
        """The verifier's step checks where the new piece meets the old steps: around node i (relocations before
        it may have merged) and on the last moves before steps[tail:], the old steps kept after node j."""
        return not (check_steps(self.problem, steps, i - 3, i + 1) or check_steps(self.problem, steps, tail - 3, tail))

    def attempt(self, node: Node, mode: tuple[Mode, ...], targets: tuple[np.ndarray, ...], steps: list[Step], j: int,
                to_goal: bool) -> list[Step] | None:
        """The new piece from the node to step j under the mode (its steps, then steps[j:]; for the goal, its
        steps to a rest in the goal), the node's fingers kept if they reach j, else relocated; None if neither
        does."""
        motion = self.search.first_motion(node, node.fingers, mode, targets) if node.fingers else None
        if motion is not None:
            piece = self.piece(node, node.fingers, None, mode, *motion, steps, j, to_goal)
            if piece is not None:
                return piece
        change = self.search.change_fingers(node, mode, targets)
        if change is None:
            return None
        return self.piece(node, *change[:2], mode, *change[2:], steps, j, to_goal)

    def piece(self, node: Node, fingers: tuple[Finger, ...], relocation: Solution | None, mode: tuple[Mode, ...],
              target: ArrayLike, first: Solution, steps: list[Step], j: int, to_goal: bool) -> list[Step] | None:
        """Integrate toward target and make the piece's steps if the segment reaches step j, or the goal (also on
        the way to another node: the search's goal test cuts the segment there)."""
        segment = self.search.integrate(node, fingers, mode, target, first, self.should_stop)
        if not segment.moved or (self.search.settings.stability_margin_min is not None
                                 and not self.search.stable_segment(fingers, segment)):
            return None
        head = [] if relocation is None else [relocation_step(node.q, node.fingers, node.contacts, relocation)]
        end = segment.poses[-1]
        if self.input.solved and self.problem.in_goal(end) and self.search.holds_at(end, fingers):
            return head + self.motions(segment, fingers) + [rest_step(self.world, end, fingers, segment.end_contacts)]
        if to_goal:
            return None
        landing = self.landing(segment, fingers, steps[j], target)
        if landing is None:
            return None
        tail = self.handover(fingers, steps, j)
        return None if tail is None else head + self.motions(segment, fingers) + [landing] + tail

    def motions(self, segment: Segment, fingers: tuple[Finger, ...]) -> list[Step]:
        """The segment's motion steps, with stability margins when the plan carries them."""
        margins = None
        if self.margins:
            margins = [self.search.step_margin(segment.poses[k], fingers, segment.contacts[k], segment.modes[k], s.v)
                       for k, s in enumerate(segment.solutions)]
        return motion_steps(segment, fingers, margins)

    def landing(self, segment: Segment, fingers: tuple[Finger, ...], step: Step, target: ArrayLike) -> Step | None:
        """The motion step from the segment's end onto the step's pose under the segment's last mode, if the
        segment got within REACHED_DISTANCE of the target and the mode allows that twist within LANDING."""
        if segment.stop is not Stop.REACHED or float(np.linalg.norm(desired_twist(segment.poses[-1], target))
                                                        ) >= REACHED_DISTANCE:
            return None
        q_end, goal = segment.poses[-1], np.array(step.q)
        match = match_contacts(segment.contacts[-1], segment.poses[-2], segment.end_contacts, q_end)
        if -1 in match:
            return None
        modes = tuple(segment.modes[-1][m] for m in match)
        xi = se2.body_twist(q_end, goal)
        solution = self.world.solve(q_end, fingers, segment.end_contacts, modes, xi)
        if not solution.feasible or float(np.linalg.norm(solution.v - xi)) > (
                LANDING_ABSOLUTE + LANDING * float(np.linalg.norm(xi))):
            return None
        landed = Segment(np.array([q_end, goal]), (segment.end_contacts,), (modes,), (solution,),
                         self.world.contacts(goal), Stop.REACHED)
        return self.motions(landed, fingers)[0]

    def handover(self, fingers: tuple[Finger, ...], steps: list[Step], j: int) -> list[Step] | None:
        """steps[j:], after a relocation at j's pose from these fingers to step j's when they differ (the fingers
        both hold and the environment must hold the object); None when they cannot."""
        if {_key(f) for f in fingers} == set(steps[j].finger_key()):
            return steps[j:]
        q = np.array(steps[j].q, dtype=float)
        relocation = self.relocation(q, fingers, steps[j])
        return None if relocation is None else [relocation] + steps[j:]

    def relocation(self, q: ArrayLike, fingers: tuple[Finger, ...], after: Step) -> Step | None:
        """The relocation step at q from these fingers to those of `after`, if the fingers both hold and the
        environment hold the object (World.hold); else None."""
        contacts = self.world.contacts(q)
        staying = set(after.finger_key())
        kept = tuple(f for f in fingers if _key(f) in staying)
        hold = self.world.hold(q, kept, contacts)
        if not hold.feasible:
            return None
        node = Node(q, fingers, contacts)
        return relocation_step(q, fingers, contacts, self.search.relocation_forces(node, kept, hold))

    def fingers(self, step: Step) -> tuple[Finger, ...]:
        """The step's fingers as Finger records."""
        return tuple(finger_on(self.problem, f.finger, f.p, f.n) for f in step.fingers)


def _key(finger: Finger) -> tuple:
    """The finger's placement as Step.finger_key lists it."""
    return finger.index, finger.point, finger.normal


def merged_relocations(simplifier: Simplifier, steps: list[Step]) -> list[Step]:
    """Consecutive relocations at one pose (A to B, then B to C) merged into one (A to C) where the fingers A and
    C share hold the object, or dropped when C is A."""
    out = list(steps)
    k = 0
    while k + 2 < len(out):
        a, b, c = out[k], out[k + 1], out[k + 2]
        if not (a.q == b.q == c.q):
            k += 1
            continue
        if same_fingers(a, c):
            del out[k:k + 2]
            continue
        merged = simplifier.relocation(np.array(a.q, dtype=float), simplifier.fingers(a), c)
        if merged is None:
            k += 1
            continue
        out[k:k + 2] = [merged]
    return out
