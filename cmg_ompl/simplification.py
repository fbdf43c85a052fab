"""Contact-aware path simplification: shortcuts under the search's own physics, free of OMPL.

A plan's nodes are its first and last steps and every step whose contact state (touching-contact modes, finger
placements) differs from the step before: where a mode changes or the fingers relocate. From node i, nearest the start
first, the simplifier aims at the last node and then at the next REACH nodes j, furthest first, and stops at the first
aim that shortens the plan. An aim is tried with node i's fingers, then with the PLACEMENTS latest placements the plan
uses from node j back to node i (put on by a relocation at i that the fingers kept and the environment hold), and,
toward the goal, with the placements CHANGE-MANIP-CONTACT samples. With each, a chain of at most MAX_LINKS integrations
runs toward the aim: each link under every contact mode of the pose it starts from (the search's CLOSEST-FEASIBLE-VEL
and FORWARD-INTEGRATE, ended at its closest approach to the aim), the link that gets nearest the aim continuing the
chain. A link ends the piece when the search's
goal test cuts it (the object rests in the goal), or when it passes within REACHED_DISTANCE of a later step's pose and
one more step under its mode lands on that pose exactly (its twist within LANDING of what the mode allows); fingers
that differ from that step's hand over by a relocation there. Of the pieces an aim yields the one with the fewest runs
wins (then relocations, motion states, distinct contact states, steps); it replaces the plan from node i if the plan
gets no worse in runs, relocations and distinct contact states and better in one of them or in steps. Every new step
comes from the search's own physics (integrations, holds, relocations), as the search's steps do; the verifier, which
shares none of that code, checks the result where plans are returned (`cmg-ompl plan`, the benchmarks, the tests).

What keeps it cheap: each integration is remembered per (pose, fingers, mode, targets), so aims and finger options
that repeat one cost nothing, and in the vertical plane a motion no finger ended is followed with other fingers
(Extender.integrate's paths) and eq. 5's two halves are remembered (RememberingWorld); an integration stops where it
stops closing on its target; sampled fingers start their chain under the mode they were sampled for; other placements
are not tried where they could only add a relocation (may_relocate); and a plan at the floor of the counts the paper
compares (at_floor) is returned at once, whether it came so or a shortcut took it there (the other finger options of
that aim and the later nodes are not tried). Measurements: docs/simplify.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable, Iterator, Sequence, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from . import se2
from .export import motion_steps, relocation_step, rest_step
from .fingers import Finger, finger_on, fingers_ok
from .integrate import REACHED_DISTANCE, Segment, Stop, desired_twist, match_contacts
from .modes import Mode
from .extender import Extender, node_modes, turn_targets
from .settings import Settings
from .trajectory import Step, Trajectory
from .tree import Node

if TYPE_CHECKING:
    from .problem import Problem

MAX_LINKS = 3
"""A shortcut chains at most this many integrations with the same fingers (each ends where a contact appears or the
mode stops the object)."""

PLACEMENTS = 2
"""An aim tries at most this many of the plan's placements (the latest first) besides the node's own."""

REACH = 3
"""Besides the last node, the shortcuts from node i try the REACH nodes after it: the attempts grow linearly with the
plan's nodes (farther nodes were rarely reached, and trying them all made P7's simplification 15-30 times its
planning time; on Table I's plans 3 gives the same counts as 4 for 9 % fewer QPs, 2 loses runs on P5)."""

LANDING = 1e-3
"""The landing step's twist may differ from the exact twist onto the later step's pose by this much relative to its
length (the verifier's relative velocity tolerance), and by nothing absolute: on the tabletop the load follows the
twist's direction, so a landing a few 1e-5 long with an absolute allowance could point elsewhere than its forces push
(P7 seed 38 of the paper's criterion: a 4e-5 step 25 % off)."""

Counts = tuple[int, int, int]
"""(contact_modes_in_path, finger_relocations, distinct_contact_states) of a step list."""


def node_indices(steps: Sequence[Step]) -> list[int]:
    """The first and last step and every step whose contact state (Step.mode_key) differs from the step before."""
    keys = [s.mode_key() for s in steps]
    return [k for k in range(len(steps)) if k in (0, len(steps) - 1) or keys[k] != keys[k - 1]]


def simplify(problem: Problem, trajectory: Trajectory, *, seed: int = 0, time_limit: float | None = None,
             settings: Settings | None = None, should_stop: Callable[[], bool] | None = None) -> Trajectory:
    """The trajectory with shortcuts (module docstring) under the search's settings (default Settings()), its
    stats describing the new path, stats.unsimplified the raw one and simplification_time_s the time taken.
    Deterministic for a seed unless time_limit (seconds) or should_stop() cuts it short."""
    started = time.perf_counter()
    deadline = math.inf if time_limit is None else started + time_limit
    if at_floor(trajectory):
        result = with_steps(trajectory, list(trajectory.steps))
    else:
        settings = replace(settings or Settings(), seed=seed).validated()
        simplifier = Simplifier(problem, trajectory, settings, lambda: time.perf_counter() > deadline or bool(
            should_stop is not None and should_stop()))
        result = with_steps(trajectory, simplifier.run())
    previous = trajectory.simplification_time_s or 0.0
    return replace(result, simplification_time_s=previous + time.perf_counter() - started)


def at_floor(trajectory: Trajectory) -> bool:
    """Whether the plan is already as compact as the counts the paper compares allow: one motion state, and no
    relocation but the one that puts the fingers on at the start. No shortcut can lower those; it could at most
    merge the final rest into the motion's run, so such a plan is returned as it is."""
    put_on = 0 if trajectory.steps[0].fingers else 1
    return trajectory.motion_states <= 1 and trajectory.finger_relocations <= put_on


def with_steps(trajectory: Trajectory, steps: list[Step]) -> Trajectory:
    """The trajectory with these steps, its path_nodes their node count, and stats.unsimplified the raw path's
    counts (kept from the input when it was simplified before)."""
    raw = trajectory.unsimplified or trajectory.path_stats()
    return replace(trajectory, steps=tuple(steps), path_nodes=len(node_indices(steps)), unsimplified=raw)


class Simplifier:
    """Shortcuts over one plan's steps, with an Extender on the problem for its physics and its random stream."""

    def __init__(self, problem, trajectory: Trajectory, settings: Settings, should_stop: Callable[[], bool]):
        self.problem = problem
        self.input = trajectory
        self.extender = Extender(problem, settings, remember=True)
        self.world = self.extender.world
        self.should_stop = should_stop
        self.margins = settings.stability_margin_min is not None or trajectory.min_stability_margin is not None
        self.segments: dict[tuple, Segment | None] = {}
        self.paths: dict[tuple, Segment] = {}
        self.nodes: dict[tuple, Node] = {}
        self.pose_modes: dict[bytes, list[tuple[Mode, ...]]] = {}

    def counts(self, steps: list[Step]) -> Counts:
        """The counts a shortcut must not worsen."""
        t = replace(self.input, steps=tuple(steps))
        return t.contact_modes_in_path, t.finger_relocations, t.distinct_contact_states

    def rank(self, steps: list[Step]) -> tuple[int, ...]:
        """The order of the pieces an aim yields, fewest first: runs, relocations, motion states, distinct contact
        states, steps."""
        runs, relocations, distinct = self.counts(steps)
        return runs, relocations, replace(self.input, steps=tuple(steps)).motion_states, distinct, len(steps)

    def run(self) -> list[Step]:
        """Shortcut from each node in turn to the furthest node it reaches: the last one, else one of the REACH
        nodes after it."""
        steps = list(self.input.steps)
        i = 0
        while not self.should_stop():
            later = [k for k in node_indices(steps) if k > i]
            if not later:
                break
            node = self.node(steps, i)
            for j in dict.fromkeys([later[-1], *reversed(later[:REACH])]):
                shorter = self.shortcut(steps, node, i, j)
                if shorter is not None:
                    steps = shorter
                    break
                if self.should_stop():
                    break
            if self.floor(steps):
                break
            i = next((k for k in node_indices(steps) if k > i), len(steps))
        return steps

    def node(self, steps: list[Step], i: int) -> Node:
        """Step i as a search node (its pose, fingers and contacts), one per pose and placement."""
        key = (steps[i].q, steps[i].finger_key())
        if key not in self.nodes:
            q = np.array(steps[i].q, dtype=float)
            self.nodes[key] = Node(q, self.fingers(steps[i]), self.world.contacts(q))
        return self.nodes[key]

    def shortcut(self, steps: list[Step], node: Node, i: int, j: int) -> list[Step] | None:
        """The steps with the piece from node i (the node: its pose, fingers and contacts) onward replaced by the
        best chain toward node j's pose (for the last step of a solved plan: the goal) that lands on a later step
        or rests in the goal, if that makes the plan better (module docstring); else None."""
        goal = None if not (self.input.solved and j == len(steps) - 1) else self.problem.goal_for
        aim = goal or (lambda _q: np.array(steps[j].q, dtype=float))
        best, best_rank = None, None
        for fingers, head, modes in self.finger_options(node, steps, i, j, goal is not None):
            for piece in self.chains(node, fingers, aim, steps, i, goal is not None, modes):
                candidate = self.merged(steps[:i] + head + piece, i)
                rank = self.rank(candidate)
                if best_rank is None or rank < best_rank:
                    best, best_rank = candidate, rank
            if best is not None and self.floor(best):
                break
        return best if best is not None and self.better(best, steps) else None

    def floor(self, steps: list[Step]) -> bool:
        """Whether the steps are at the floor of the counts the paper compares (at_floor): no later shortcut or
        other finger option can lower them."""
        return at_floor(replace(self.input, steps=tuple(steps)))

    def chains(self, node: Node, fingers: tuple[Finger, ...], aim: Callable[[np.ndarray], np.ndarray],
               steps: list[Step], i: int, to_goal: bool, modes: list[tuple[Mode, ...]] | None = None
               ) -> list[list[Step]]:
        """Pieces from the node with these fingers: up to MAX_LINKS integrations toward aim(q), each under every
        mode of the pose it starts from (the first under `modes` when given); the pieces of the first link that ends
        one (see ending) are the answer, else the link that gets nearest the aim continues the chain while it gets
        nearer."""
        motions: list[Step] = []
        for _ in range(MAX_LINKS):
            targets = turn_targets(node.q, aim(node.q))
            gap = float(np.linalg.norm(desired_twist(node.q, targets[0])))
            pieces, nearest, nearest_gap = [], None, gap - REACHED_DISTANCE
            for mode in modes or self.modes(node):
                if self.should_stop():
                    return pieces
                segment = self.segment(node, fingers, mode, targets)
                if segment is None:
                    continue
                ending = self.ending(segment, fingers, steps, i, to_goal)
                if ending is not None:
                    pieces.append(motions + ending)
                    continue
                end_gap = float(np.linalg.norm(desired_twist(segment.poses[-1], aim(segment.poses[-1]))))
                if end_gap < nearest_gap:
                    nearest, nearest_gap = segment, end_gap
            if pieces or nearest is None:
                return pieces
            motions = motions + self.motions(nearest, fingers)
            node, modes = Node(nearest.poses[-1], fingers, nearest.end_contacts), None
        return []

    def modes(self, node: Node) -> list[tuple[Mode, ...]]:
        """The node's contact modes, enumerated once per pose (chains that other aims repeat reach the same poses)."""
        key = node.q.tobytes()
        if key not in self.pose_modes:
            self.pose_modes[key] = node_modes(node)
        return self.pose_modes[key]

    def segment(self, node: Node, fingers: tuple[Finger, ...], mode: tuple[Mode, ...],
                targets: tuple[np.ndarray, ...]) -> Segment | None:
        """The search's FORWARD-INTEGRATE from the node with the fingers under the mode toward the first target
        CLOSEST-FEASIBLE-VEL moves it to, ended at its closest approach to that target, if it moves and (with
        stability_margin_min) every step is stable enough; remembered per (pose, fingers, mode, targets), the pose
        fixing the contacts; None when interrupted."""
        key = (node.q.tobytes(), node_key(fingers), mode, b"".join(t.tobytes() for t in targets))
        if key in self.segments:
            return self.segments[key]
        motion = self.extender.first_motion(node, fingers, mode, targets)
        segment = None if motion is None else self.extender.integrate(node, fingers, mode, *motion, self.should_stop,
                                                                      until_closest=True, paths=self.paths)
        if segment is not None and segment.stop is Stop.INTERRUPTED:
            return None
        if segment is not None and (not segment.moved or (self.extender.settings.stability_margin_min is not None
                                                          and not self.extender.stable_segment(fingers, segment))):
            segment = None
        self.segments[key] = segment
        return segment

    def ending(self, segment: Segment, fingers: tuple[Finger, ...], steps: list[Step], i: int, to_goal: bool
               ) -> list[Step] | None:
        """The segment's steps to a rest in the goal if the search's goal test cut it there (the plan is solved),
        else (not toward the goal) up to the latest later step it lands on (see landing) and the plan from there."""
        end = segment.poses[-1]
        if self.input.solved and self.problem.in_goal(end) and self.extender.holds_at(end, fingers):
            return self.motions(segment, fingers) + [rest_step(self.world, end, fingers, segment.end_contacts)]
        if to_goal:
            return None
        for m, k in self.passes(segment, steps, i):
            landing = self.landing(prefix(segment, m), fingers, steps[k])
            if landing is None:
                continue
            tail = self.handover(fingers, steps, k)
            if tail is not None:
                return self.motions(prefix(segment, m), fingers) + [landing] + tail
        return None

    def finger_options(self, node: Node, steps: list[Step], i: int, j: int, to_goal: bool
                       ) -> Iterator[tuple[tuple[Finger, ...], list[Step], list[tuple[Mode, ...]] | None]]:
        """The fingers an attempt from node i may use, each with the relocation step that puts them on (none for the
        node's own) and the modes its first link tries (None: all): the node's fingers, then node j's, then those the
        plan uses between them, latest first, PLACEMENTS of them at most (a placement counts when its fingers are
        clear of the environment at node i and the fingers they keep hold the object there with the environment);
        toward the goal, then, for each mode, fingers CHANGE-MANIP-CONTACT samples to move the object under it,
        tried under that mode only (as EXTEND does). Only the node's own fingers when another placement could only
        add a relocation (see may_relocate)."""
        seen = {node_key(node.fingers)} if node.fingers else set()
        if node.fingers:
            yield node.fingers, [], None
        if not may_relocate(steps, i):
            return
        placements = 0
        for k in [j, *range(j - 1, i, -1)]:
            key = steps[k].finger_key()
            if placements == PLACEMENTS:
                break
            if not key or key in seen:
                continue
            seen.add(key)
            fingers = self.fingers(steps[k])
            if not fingers_ok(self.problem, self.world.env, fingers, node.q):
                continue
            relocation = self.relocation(node.q, node.fingers, steps[k])
            if relocation is not None:
                placements += 1
                yield fingers, [relocation], None
        if not to_goal:
            return
        targets = turn_targets(node.q, self.problem.goal_for(node.q))
        for mode in self.modes(node):
            change = None if self.should_stop() else self.extender.change_fingers(node, mode, targets)
            if change is not None and node_key(change[0]) not in seen:
                seen.add(node_key(change[0]))
                yield change[0], [relocation_step(node.q, node.fingers, node.contacts, change[1])], [mode]

    def better(self, new: list[Step], old: list[Step]) -> bool:
        """No count worse and one better, or all equal and fewer steps."""
        a, b = self.counts(new), self.counts(old)
        return all(x <= y for x, y in zip(a, b)) and (a != b or len(new) < len(old))

    def merged(self, steps: list[Step], i: int) -> list[Step]:
        """The steps with consecutive relocations at node i's pose (A to B, then B to C) merged into one (A to C)
        where the fingers A and C share hold the object, or dropped when C is A."""
        out = list(steps)
        k = max(i - 2, 0)
        while k <= i and k + 2 < len(out):
            a, b, c = out[k], out[k + 1], out[k + 2]
            if not (a.q == b.q == c.q):
                k += 1
                continue
            if a.finger_key() == c.finger_key():
                del out[k:k + 2]
                continue
            merged = self.relocation(np.array(a.q, dtype=float), self.fingers(a), c)
            if merged is None:
                k += 1
                continue
            out[k:k + 2] = [merged]
        return out

    def passes(self, segment: Segment, steps: list[Step], i: int) -> list[tuple[int, int]]:
        """(m, k) where the segment's pose m comes within REACHED_DISTANCE of step k > i's pose, the Euclidean norm
        of (dx, dy, dtheta), the latest step first, then the earliest pose: where a landing may go."""
        later = np.array([s.q for s in steps[i + 1:]], dtype=float)
        poses = segment.poses[1:]
        gaps = np.linalg.norm(poses[:, None, :] - later[None, :, :], axis=2)
        m, k = np.nonzero(gaps < REACHED_DISTANCE)
        order = np.lexsort((m, -k))
        return [(int(m[o]) + 1, int(k[o]) + i + 1) for o in order]

    def motions(self, segment: Segment, fingers: tuple[Finger, ...]) -> list[Step]:
        """The segment's motion steps, with stability margins when the plan carries them."""
        margins = None
        if self.margins:
            margins = [self.extender.step_margin(segment.poses[k], fingers, segment.contacts[k], segment.modes[k], s.v)
                       for k, s in enumerate(segment.solutions)]
        return motion_steps(segment, fingers, margins)

    def landing(self, segment: Segment, fingers: tuple[Finger, ...], step: Step) -> Step | None:
        """The motion step from the segment's end onto the step's pose under the segment's last mode, if the mode
        allows that twist within LANDING and the fingers are clear of the environment there (the step's own
        fingers may differ)."""
        q_end, goal = segment.poses[-1], np.array(step.q)
        if not fingers_ok(self.problem, self.world.env, fingers, goal):
            return None
        match = match_contacts(segment.contacts[-1], segment.poses[-2], segment.end_contacts, q_end)
        if -1 in match:
            return None
        modes = tuple(segment.modes[-1][m] for m in match)
        xi = se2.body_twist(q_end, goal)
        solution = self.world.solve(q_end, fingers, segment.end_contacts, modes, xi)
        if not solution.feasible or float(np.linalg.norm(solution.v - xi)) > LANDING * float(np.linalg.norm(xi)):
            return None
        landed = Segment(np.array([q_end, goal]), (segment.end_contacts,), (modes,), (solution,),
                         self.world.contacts(goal), Stop.REACHED)
        return self.motions(landed, fingers)[0]

    def handover(self, fingers: tuple[Finger, ...], steps: list[Step], j: int) -> list[Step] | None:
        """steps[j:], after a relocation at j's pose from these fingers to step j's when they differ (the fingers
        both hold and the environment must hold the object); None when they cannot."""
        if set(node_key(fingers)) == set(steps[j].finger_key()):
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
        return relocation_step(q, fingers, contacts, self.extender.relocation_forces(node, kept, hold))

    def fingers(self, step: Step) -> tuple[Finger, ...]:
        """The step's fingers as Finger records."""
        return tuple(finger_on(self.problem, f.finger, f.p, f.n) for f in step.fingers)


def _key(finger: Finger) -> tuple:
    """The finger's placement as Step.finger_key lists it."""
    return finger.index, finger.point, finger.normal


def node_key(fingers: tuple[Finger, ...]) -> tuple:
    """The fingers' placements as Step.finger_key lists them."""
    return tuple(_key(f) for f in fingers)


def may_relocate(steps: Sequence[Step], i: int) -> bool:
    """Whether a shortcut from step i may put other fingers on without adding a relocation: the plan relocates
    after step i (the shortcut may drop that one), or just before it (merged may fold the two into one). A plan's
    counts (Counts) only grow as steps are appended, so otherwise the relocations of steps[:i], one more, and
    whatever follows exceed the plan's and better() rejects the shortcut."""
    if i > 0 and steps[i - 1].q == steps[i].q:
        return True
    return any(a.q == b.q and a.finger_key() != b.finger_key() for a, b in zip(steps[i:], steps[i + 1:]))


def prefix(segment: Segment, m: int) -> Segment:
    """The segment's first m motions, ending at poses[m]."""
    if m == len(segment.solutions):
        return segment
    return Segment(segment.poses[:m + 1], segment.contacts[:m], segment.modes[:m], segment.solutions[:m],
                   segment.contacts[m], Stop.REACHED)
