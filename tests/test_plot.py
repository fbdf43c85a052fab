"""Headless rendering of problems, plans, trees and animations (cmg_ompl.plot)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from cmg_ompl import plot, se2
from cmg_ompl.loader import load_problem
from cmg_ompl.problem import Problem
from cmg_ompl.trajectory import EnvContact, FingerContact, Step, Trajectory
from conftest import PROBLEM_FILES

PICTURE_SIZE = (round(plot.FIGSIZE[0] * plot.DPI), round(plot.FIGSIZE[1] * plot.DPI))
GIF_SIZE = (round(plot.GIF_FIGSIZE[0] * plot.GIF_DPI), round(plot.GIF_FIGSIZE[1] * plot.GIF_DPI))
GIF_BYTES_LIMIT = 5_000_000

PUSH_FINGER = FingerContact(0, (0.5, 0.1), (-1.0, 0.0), (4.0, 0.5))
TOP_FINGER = FingerContact(0, (0.2, 0.5), (0.0, -1.0), (3.0, 0.0))
SIDE_FINGER = FingerContact(1, (-0.5, 0.2), (1.0, 0.0), (2.0, -1.0))


def touching(problem: Problem, q, mode: str) -> tuple[EnvContact, ...]:
    """The object's vertices on P1's floor (y = 0) or wall (x = 0) at q, with mode and a made-up force."""
    contacts = []
    for x, y in problem.obj.posed(q):
        if abs(y) < 0.02:
            contacts.append(EnvContact((x, 0.0), (0.0, 1.0), mode, (5.0, 1.0)))
        if abs(x) < 0.02:
            contacts.append(EnvContact((0.0, y), (1.0, 0.0), mode, (2.0, 0.0)))
    return tuple(contacts)


def segment(problem: Problem, q_from, q_to, count: int, fingers, mode: str) -> list[Step]:
    """count steps from q_from towards q_to (q_to excluded) along the constant-twist motion."""
    poses = [se2.interpolate(q_from, q_to, t) for t in np.arange(count) / count]
    return [Step(tuple(map(float, q)), fingers, touching(problem, q, mode)) for q in poses]


def p1_trajectory(problem: Problem, per_segment: int = 5) -> Trajectory:
    """Push the block left, relocate the fingers once, push it to the wall and tip it into the goal pose."""
    start, middle, wall = problem.start, np.array([1.5, 0.5, 0.0]), np.array([0.5, 0.5, 0.0])
    before = segment(problem, start, middle, per_segment, (PUSH_FINGER,), "left")
    before.append(Step(tuple(map(float, middle)), (PUSH_FINGER,), touching(problem, middle, "fixed")))
    after = segment(problem, middle, wall, per_segment, (TOP_FINGER, SIDE_FINGER), "left")
    tip = segment(problem, wall, problem.goal, per_segment, (TOP_FINGER, SIDE_FINGER), "fixed")
    end = Step(tuple(map(float, problem.goal)), (TOP_FINGER, SIDE_FINGER), touching(problem, problem.goal, "fixed"))
    steps = tuple(before + after + tip + [end])
    return Trajectory(problem=problem.name, solved=True, seed=1, planning_time_s=0.1, steps=steps, tree_nodes=4,
                      path_nodes=3)


def p1_tree(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """A four-node tree: the start, two children, one grandchild at the goal."""
    poses = np.array([problem.start, [1.5, 0.5, 0.0], [2.0, 2.0, 0.5], problem.goal])
    return poses, np.array([-1, 0, 0, 1])


def assert_png(path: Path) -> None:
    """The file is a PNG of PICTURE_SIZE."""
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size == PICTURE_SIZE


def gif_frames(path: Path) -> int:
    """The number of frames of a GIF of GIF_SIZE."""
    with Image.open(path) as image:
        assert image.format == "GIF"
        assert image.size == GIF_SIZE
        return sum(1 for _ in ImageSequence.Iterator(image))


def test_synthetic_trajectory_has_one_relocation(p1):
    assert p1_trajectory(p1).finger_relocations == 1


@pytest.mark.parametrize("problem_file", PROBLEM_FILES, ids=lambda p: p.stem)
def test_draw_problem_every_benchmark(problem_file, tmp_path):
    out = tmp_path / f"{problem_file.stem}.png"
    plot.draw_problem(load_problem(problem_file), out)
    assert_png(out)


def test_draw_plan(p1, tmp_path):
    out = tmp_path / "plan.png"
    plot.draw_plan(p1, p1_trajectory(p1), out)
    assert_png(out)


def test_draw_plan_with_tree_accepts_str_path(p1, tmp_path):
    out = tmp_path / "plan_tree.png"
    plot.draw_plan(p1, p1_trajectory(p1), str(out), tree=p1_tree(p1))
    assert_png(out)


def test_draw_plan_single_step(p1, tmp_path):
    step = Step(tuple(map(float, p1.start)), (), ())
    trajectory = Trajectory(problem=p1.name, solved=False, seed=0, planning_time_s=0.0, steps=(step,),
                            tree_nodes=1, path_nodes=1)
    out = tmp_path / "single.png"
    plot.draw_plan(p1, trajectory, out)
    assert_png(out)


def test_draw_tree(p1, tmp_path):
    poses, parents = p1_tree(p1)
    out = tmp_path / "tree.png"
    plot.draw_tree(p1, poses, parents, [0, 1, 3], out)
    assert_png(out)


def test_animate_writes_a_small_multi_frame_gif(p1, tmp_path):
    out = tmp_path / "plan.gif"
    trajectory = p1_trajectory(p1)
    plot.animate(p1, trajectory, out, fps=5)
    assert gif_frames(out) == len(trajectory.steps)
    assert out.stat().st_size < GIF_BYTES_LIMIT


def test_animate_caps_the_frames_of_a_long_plan(p1, tmp_path):
    out = tmp_path / "long.gif"
    plot.animate(p1, p1_trajectory(p1, per_segment=170), out, max_frames=30)
    assert 1 < gif_frames(out) <= 30
    assert out.stat().st_size < GIF_BYTES_LIMIT


def test_frame_indices_keep_both_sides_of_every_relocation(p1):
    steps = p1_trajectory(p1, per_segment=170).steps
    frames = plot.frame_indices(steps)
    assert {0, 170, 171, len(steps) - 1} <= set(frames)
    assert len(frames) <= plot.MAX_FRAMES
    assert plot.frame_indices(steps, max_frames=1) == [170]


def test_step_events(p1):
    steps = p1_trajectory(p1).steps
    assert plot.step_event(steps, 0) == "slide"
    assert plot.step_event(steps, 5) == "relocate"
    assert plot.step_event(steps, 11) == "pivot"
    assert plot.step_event(steps, len(steps) - 1) == "end"


def test_step_events_push_move_and_hold():
    rest = (EnvContact((0.0, 0.0), (0.0, 1.0), "fixed", (10.0, 0.0)),)
    apart = (EnvContact((0.0, 0.0), (0.0, 1.0), "separate", (0.0, 0.0)),)
    q0, q1 = (0.0, 0.5, 0.0), (0.0, 0.6, 0.0)
    assert plot.step_event([Step(q0, (PUSH_FINGER,), rest), Step(q1, (PUSH_FINGER,), rest)], 0) == "push"
    assert plot.step_event([Step(q0, (PUSH_FINGER,), apart), Step(q1, (PUSH_FINGER,), ())], 0) == "move"
    assert plot.step_event([Step(q0, (PUSH_FINGER,), rest), Step(q0, (PUSH_FINGER,), rest)], 0) == "hold"
    turned = (0.0, 0.5, 0.1 * math.pi)
    assert plot.step_event([Step(q0, (PUSH_FINGER,), rest), Step(turned, (PUSH_FINGER,), rest)], 0) == "pivot"


@pytest.mark.parametrize("size, dpi, expected", [((1200, 900), None, (1200, 900)), ((800, 500), 50, (800, 500)),
                                                 (None, 200, (1400, 1100))])
def test_draw_plan_takes_a_size_in_pixels_or_a_dpi(p1, tmp_path, size, dpi, expected):
    out = tmp_path / "plan.png"
    plot.draw_plan(p1, p1_trajectory(p1), out, size=size, dpi=dpi)
    with Image.open(out) as image:
        assert image.size == expected


def test_animate_takes_a_size_in_pixels(p1, tmp_path):
    out = tmp_path / "plan.gif"
    plot.animate(p1, p1_trajectory(p1), out, max_frames=3, size=(320, 240))
    with Image.open(out) as image:
        assert image.size == (320, 240)


def test_default_gif_is_larger_than_350_by_280():
    assert GIF_SIZE[0] > 350 and GIF_SIZE[1] > 280


def test_show_draws_the_start_fingers(tmp_path, monkeypatch):
    problem = load_problem(next(path for path in PROBLEM_FILES if path.name.startswith("p6")))
    assert problem.start_fingers
    axes = []
    original = plot._draw_start_fingers
    monkeypatch.setattr(plot, "_draw_start_fingers", lambda ax, problem: (original(ax, problem), axes.append(ax)))
    plot.draw_problem(problem, tmp_path / "p6.png")
    assert {"0", "1"} <= {text.get_text() for text in axes[0].texts}
    assert "start fingers" in axes[0].get_legend_handles_labels()[1]


def outlines(fig) -> dict[str, np.ndarray]:
    """The object outlines of a figure's axes by label (start, goal, end of the plan)."""
    return {patch.get_label(): patch.get_xy()[:-1] for patch in fig.axes[0].patches
            if patch.get_label() in ("start", "goal", "end of the plan")}


def test_the_plan_and_the_animation_mark_the_last_pose_apart_from_a_free_goal_axis(p1):
    # with x free, the plan may end anywhere along x: the goal is drawn where the region meets the last pose
    free_x = replace(p1, goal_tolerance=np.array([math.inf, 0.2, 0.2]))
    trajectory = p1_trajectory(p1)
    steps = trajectory.steps[:-4]                      # stop short of the nominal goal: x = 0.5 + ...
    short = replace(trajectory, steps=steps)
    end = np.array(steps[-1].q)
    for fig in (plot.plan_figure(free_x, short), plot.animation_figure(free_x, short)[0]):
        drawn = outlines(fig)
        assert np.allclose(drawn["end of the plan"], p1.obj.posed(end))
        assert np.allclose(drawn["goal"], p1.obj.posed([end[0], *p1.goal[1:]]))
        assert not np.allclose(drawn["goal"], p1.obj.posed(p1.goal))
    assert np.allclose(outlines(plot.plan_figure(p1, short))["goal"], p1.obj.posed(p1.goal))


def test_the_tree_title_counts_the_path_it_draws_beside_the_plans(p1):
    poses, parents = p1_tree(p1)
    assert plot.tree_figure(p1, poses, parents, [0, 1, 3]).axes[0].get_title() == \
        "p1_move_pivot: tree nodes 4, search path nodes 3"
    title = plot.tree_figure(p1, poses, parents, [0, 1, 3], plan_path_nodes=2).axes[0].get_title()
    assert title == "p1_move_pivot: tree nodes 4, search path nodes 3 (the plan's path nodes: 2)"
