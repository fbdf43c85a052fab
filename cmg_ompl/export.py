"""Trajectory export: the path to a tree's best node as a `Trajectory`, one step per pose (see cmg_ompl.trajectory).

The step builders (relocation_step, motion_steps, rest_step) serve any chain of motions, the simplifier's too."""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Sequence

from numpy.typing import ArrayLike

from .contacts import Contacts
from .fingers import Finger
from .integrate import Segment, World
from .mechanics import Solution
from .modes import Mode
from .trajectory import Step, Trajectory, contacts_at, fingers_at
from .tree import Node, Tree

if TYPE_CHECKING:
    from .extender import Extender
    from .search import Search

Margins = Callable[[int], Sequence[float]]
"""margins(index): the stability margin of every motion step of the node's segment."""


def relocation_step(q: ArrayLike, fingers: tuple[Finger, ...], contacts: Contacts, relocation: Solution) -> Step:
    """The step at pose q where the fingers change: the old fingers with the forces that hold the object meanwhile
    (zero on the released ones), every contact sticking."""
    return Step(tuple(q), fingers_at(fingers, relocation.finger_forces),
                contacts_at(contacts, (Mode.FIXED,) * len(contacts), relocation.env_forces))


def motion_steps(segment: Segment, fingers: tuple[Finger, ...], margins: Sequence[float | None] | None = None
                 ) -> list[Step]:
    """One step per motion of the segment: its start pose, the fingers' and contacts' forces, the contacts' modes
    and, when given, its stability margin."""
    step_margins = (None,) * len(segment.solutions) if margins is None else margins
    return [Step(tuple(segment.poses[k]), fingers_at(fingers, solution.finger_forces),
                 contacts_at(segment.contacts[k], segment.modes[k], solution.env_forces), margin)
            for k, (solution, margin) in enumerate(zip(segment.solutions, step_margins))]


def rest_step(world: World, q: ArrayLike, fingers: tuple[Finger, ...], contacts: Contacts) -> Step:
    """The last step: the forces that hold the object still at q (World.hold, none if infeasible)."""
    hold = world.hold(q, fingers, contacts)
    return Step(tuple(q), fingers_at(fingers, hold.finger_forces if hold.feasible else None),
                contacts_at(contacts, (Mode.FIXED,) * len(contacts), hold.env_forces if hold.feasible else None))


def path_trajectory(tree: Tree, world: World, margins: Margins | None, seed: int, planning_time_s: float,
                    trees: int = 1, step_length: float | None = None) -> Trajectory:
    """Every step of the path to the tree's best node, start to end: a relocation step at the old pose where the
    fingers change, the segment's motion steps (with margins(index) when margins is given), and a last step with
    the forces that hold the object at the end pose."""
    path = tree.path_indices()
    steps: list[Step] = []
    for parent, child in zip(path, path[1:]):
        before, node = tree.nodes[parent], tree.nodes[child]
        if node.relocation is not None:
            steps.append(relocation_step(before.q, before.fingers, before.contacts, node.relocation))
        steps.extend(motion_steps(node.segment, node.fingers, None if margins is None else margins(child)))
    last = tree.nodes[path[-1]]
    steps.append(rest_step(world, last.q, last.fingers, last.contacts))
    return Trajectory(problem=tree.problem.name, solved=tree.goal_index is not None, seed=seed,
                      planning_time_s=planning_time_s, steps=tuple(steps),
                      tree_nodes=sum(1 for n in tree.nodes if not n.waypoint), path_nodes=len(path), trees=trees,
                      step_length=step_length)


def motion_margins(extender: Extender, node: Node) -> tuple[float, ...]:
    """The stability margin of every motion step of the node's segment (Extender.step_margin), computed once and
    kept in node.margins."""
    if node.margins is None:
        s = node.segment
        node.margins = tuple(extender.step_margin(s.poses[k], node.fingers, s.contacts[k], s.modes[k], solution.v)
                             for k, solution in enumerate(s.solutions))
    return node.margins


def search_trajectory(search: Search, planning_time_s: float = 0.0, trees: int = 1) -> Trajectory:
    """The path to the search's best node as a Trajectory (path_trajectory) of a run that grew `trees` trees; the
    motion steps carry their stability margins when stability_margin_min is set."""
    settings = search.settings
    margins = None if settings.stability_margin_min is None else (
        lambda index: motion_margins(search.extender, search.tree.nodes[index]))
    return path_trajectory(search.tree, search.extender.world, margins, settings.seed, planning_time_s, trees,
                           settings.h)
