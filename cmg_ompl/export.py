"""Trajectory export: the path to a tree's best node as a `Trajectory`, one step per pose (see cmg_ompl.trajectory)."""

from __future__ import annotations

from typing import Callable, Sequence

from .integrate import World
from .modes import Mode
from .trajectory import Step, Trajectory, contacts_at, fingers_at
from .tree import Tree

Margins = Callable[[int], Sequence[float]]
"""margins(index): the stability margin of every motion step of the node's segment."""


def path_trajectory(tree: Tree, world: World, margins: Margins | None, seed: int, planning_time_s: float,
                    trees: int = 1) -> Trajectory:
    """Every step of the path to the tree's best node, start to end: a relocation step at the old pose where the
    fingers change, the segment's motion steps (with margins(index) when margins is given), and a last step with
    the forces that hold the object at the end pose (World.hold, none if infeasible)."""
    path = tree.path_indices()
    steps: list[Step] = []
    for parent, child in zip(path, path[1:]):
        before, node = tree.nodes[parent], tree.nodes[child]
        if node.relocation is not None:
            rest = (Mode.FIXED,) * len(before.contacts)
            steps.append(Step(tuple(before.q), fingers_at(before.fingers, node.relocation.finger_forces),
                              contacts_at(before.contacts, rest, node.relocation.env_forces)))
        segment = node.segment
        step_margins = (None,) * len(segment.solutions) if margins is None else margins(child)
        for k, (solution, margin) in enumerate(zip(segment.solutions, step_margins)):
            steps.append(Step(tuple(segment.poses[k]), fingers_at(node.fingers, solution.finger_forces),
                              contacts_at(segment.contacts[k], segment.modes[k], solution.env_forces), margin))
    last = tree.nodes[path[-1]]
    hold = world.hold(last.q, last.fingers, last.contacts)
    steps.append(Step(tuple(last.q), fingers_at(last.fingers, hold.finger_forces if hold.feasible else None),
                      contacts_at(last.contacts, (Mode.FIXED,) * len(last.contacts),
                                  hold.env_forces if hold.feasible else None)))
    return Trajectory(problem=tree.problem.name, solved=tree.goal_index is not None, seed=seed,
                      planning_time_s=planning_time_s, steps=tuple(steps),
                      tree_nodes=sum(1 for n in tree.nodes if not n.waypoint), path_nodes=len(path), trees=trees)
