"""Figures and animations: the problem (paper Fig. 3), a plan (Fig. 4), the explored tree and a GIF of a plan.

Everything renders headless through matplotlib's object-oriented API (Figure + FigureCanvasAgg); nothing touches
pyplot's global state. Pictures are FIGSIZE inches at DPI (700 x 550 px); the GIF is GIF_FIGSIZE at GIF_DPI
(640 x 512 px). A `size` (width, height) in pixels and a `dpi` change that (`canvas`): fonts, line widths and arrow
heads are in points, so a size alone keeps the figure's proportions and a dpi alone scales the whole picture.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from cmg_ompl import se2
from cmg_ompl.modes import Mode
from cmg_ompl.problem import Problem
from cmg_ompl.trajectory import EnvContact, Step, Trajectory

FIGSIZE = (7.0, 5.5)
AXES_RECT = (0.07, 0.15, 0.91, 0.79)
"""The axes' left, bottom, width and height as fractions of the figure: room for the title above and the ticks
and the legend below."""
DPI = 100
GIF_FIGSIZE = (5.0, 4.0)
GIF_DPI = 128
GIF_AXES_RECT = (0.02, 0.14, 0.96, 0.79)
"""The GIF's axes leave room below for the caption."""
MAX_FAINT_OUTLINES = 40
MAX_FRAMES = 150
VIEW_MARGIN = 0.15
"""The view is the sampling box grown on every side by this fraction of its larger side."""
FORCE_VIEW_FRACTION = 0.15
"""A force as large as the object's weight is drawn this long, as a fraction of the view's larger side."""
PIVOT_ROTATION = 1e-3
"""A motion about a fixed contact turning the object more than this (radians) is a pivot."""

OBSTACLE_FACE = "#a8a8a8"
OBSTACLE_EDGE = "#5a5a5a"
START_COLOUR = "#1a9641"
GOAL_COLOUR = "#d7191c"
END_COLOUR = "#7b3294"
PATH_COLOUR = "#2c5d9e"
FINGER_COLOUR = "red"
FORBIDDEN_COLOUR = "darkorange"
WORKSPACE_COLOUR = "#9ecae1"
TREE_COLOUR = "#7a7a7a"
MODE_COLOURS = {Mode.FIXED: "tab:blue", Mode.LEFT: "tab:orange", Mode.RIGHT: "tab:purple",
                Mode.SEPARATE: "tab:grey"}

PathArg = str | PathLike
Size = tuple[int, int]
"""A picture's (width, height) in pixels."""


def canvas(figsize: tuple[float, float], dpi: int, size: Size | None = None,
           dpi_asked: int | None = None) -> tuple[tuple[float, float], float]:
    """(inches, dots per inch) of a picture whose default is figsize at dpi: `size` pixels at dpi_asked, or at
    the dpi that keeps the default width in inches (the same layout, scaled); without size, figsize at dpi_asked
    (else dpi)."""
    if size is None:
        return figsize, float(dpi_asked or dpi)
    resolution = float(dpi_asked or size[0] / figsize[0])
    return (size[0] / resolution, size[1] / resolution), resolution


def draw_problem(problem: Problem, path: PathArg, size: Size | None = None, dpi: int | None = None) -> None:
    """Draw the problem like the paper's Fig. 3: environment, start "S" and goal "G", forbidden finger edges,
    finger workspaces, the sampling box and the fingers the task starts with."""
    fig, ax = _new_figure(*canvas(FIGSIZE, DPI, size, dpi))
    _draw_obstacles(ax, problem)
    _draw_workspaces(ax, problem)
    _draw_bounds(ax, problem)
    _draw_start_goal(ax, problem, labels=True)
    _draw_forbidden_edges(ax, problem)
    _draw_start_fingers(ax, problem)
    _set_view(ax, problem)
    ax.set_title(f"{problem.name} ({problem.plane})")
    _add_legend(ax)
    fig.savefig(path, dpi=fig.dpi)


def draw_plan(problem: Problem, trajectory: Trajectory, path: PathArg,
              tree: tuple[np.ndarray, np.ndarray] | None = None, size: Size | None = None,
              dpi: int | None = None) -> None:
    """Draw a plan like the paper's Fig. 4 (plan_figure)."""
    fig = plan_figure(problem, trajectory, tree, size, dpi)
    fig.savefig(path, dpi=fig.dpi)


def plan_figure(problem: Problem, trajectory: Trajectory, tree: tuple[np.ndarray, np.ndarray] | None = None,
                size: Size | None = None, dpi: int | None = None) -> Figure:
    """The figure of draw_plan: the object solid where the fingers change (with the new finger contacts as red
    dots) and faint in between, its last pose marked apart from the goal region; tree = (poses (N, 3), parents
    (N,), -1 for the root) adds the explored tree underneath."""
    fig, ax = _new_figure(*canvas(FIGSIZE, DPI, size, dpi))
    steps = trajectory.steps
    _draw_obstacles(ax, problem)
    if tree is not None:
        _draw_tree(ax, *tree, alpha=0.35)
    _draw_path_outlines(ax, problem, steps)
    _draw_start_goal(ax, problem, labels=False, end=steps[-1].q)
    _draw_new_fingers(ax, steps)
    _set_view(ax, problem, _outline_points(problem, [s.q for s in steps]))
    status = "solved" if trajectory.solved else "unsolved"
    ax.set_title(f"{problem.name}: {status}, steps {len(steps)}, finger relocations {trajectory.finger_relocations}")
    _add_legend(ax)
    return fig


def draw_tree(problem: Problem, poses: np.ndarray, parents: np.ndarray, path_indices: Sequence[int],
              path: PathArg, waypoints: int = 0, plan_path_nodes: int | None = None) -> None:
    """Draw the explored tree (tree_figure)."""
    fig = tree_figure(problem, poses, parents, path_indices, waypoints, plan_path_nodes)
    fig.savefig(path, dpi=fig.dpi)


def tree_figure(problem: Problem, poses: np.ndarray, parents: np.ndarray, path_indices: Sequence[int],
                waypoints: int = 0, plan_path_nodes: int | None = None) -> Figure:
    """The explored tree in x-y: nodes as points, edges as lines, the search's path to its best node thick. Of the
    poses, `waypoints` are waypoint nodes; the title counts the rest as tree nodes, as the trajectory's tree_nodes
    does, and the nodes of the path drawn (waypoints included), beside the plan's path_nodes when given (a
    simplified plan has its own)."""
    fig, ax = _new_figure(FIGSIZE, DPI)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    on_path = poses[np.asarray(path_indices, dtype=int)]
    _draw_obstacles(ax, problem)
    _draw_tree(ax, poses, parents, alpha=0.8)
    ax.plot(on_path[:, 0], on_path[:, 1], color=PATH_COLOUR, linewidth=3.0, marker="o", markersize=4,
            label="search path", zorder=4)
    _draw_start_goal(ax, problem, labels=True)
    _set_view(ax, problem, poses[:, :2])
    extra = f" + {waypoints} waypoints" if waypoints else ""
    plan = "" if plan_path_nodes in (None, len(on_path)) else f" (the plan's path nodes: {plan_path_nodes})"
    ax.set_title(f"{problem.name}: tree nodes {len(poses) - waypoints}{extra}, search path nodes {len(on_path)}"
                 f"{plan}")
    _add_legend(ax)
    return fig


def animate(problem: Problem, trajectory: Trajectory, path: PathArg, fps: int = 10,
            max_frames: int = MAX_FRAMES, size: Size | None = None, dpi: int | None = None) -> None:
    """Write a GIF of the plan: the object, the fingers with their forces, the environment contacts coloured by
    mode and a caption with the step, the modes and the event; the frames are `frame_indices`."""
    fig, frame = animation_figure(problem, trajectory, size, dpi)
    steps = trajectory.steps
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=fig.dpi):
        for k in frame_indices(steps, max_frames):
            frame.show(steps, k)
            writer.grab_frame()


def animation_figure(problem: Problem, trajectory: Trajectory, size: Size | None = None,
                     dpi: int | None = None) -> tuple[Figure, _Frame]:
    """The still part of the animation (the environment, start, goal region and the plan's last pose, a mode
    legend) and its moving artists."""
    fig, ax = _new_figure(*canvas(GIF_FIGSIZE, GIF_DPI, size, dpi), GIF_AXES_RECT)
    steps = trajectory.steps
    _draw_obstacles(ax, problem)
    _draw_start_goal(ax, problem, labels=False, alpha=0.5, end=steps[-1].q)
    _set_view(ax, problem, _outline_points(problem, [s.q for s in steps]))
    ax.set_title(problem.name, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    _add_mode_legend(ax)
    return fig, _Frame(ax, problem)


def step_event(steps: Sequence[Step], k: int) -> str:
    """What happens from step k to step k + 1.

    "relocate" (same pose, other fingers), "hold" (same pose, same fingers), "slide" (a contact slides left or
    right), "pivot" (the object turns by more than PIVOT_ROTATION about a fixed contact), "push" (any other motion
    with an environment contact) or "move" (a motion without one); "end" for the last step.
    """
    if k >= len(steps) - 1:
        return "end"
    here, there = steps[k], steps[k + 1]
    if here.q == there.q:
        return "relocate" if here.finger_key() != there.finger_key() else "hold"
    modes = {c.mode for c in here.env_contacts}
    if modes & {Mode.LEFT, Mode.RIGHT}:
        return "slide"
    if Mode.FIXED in modes and abs(float(se2.wrap_angle(there.q[2] - here.q[2]))) > PIVOT_ROTATION:
        return "pivot"
    return "push" if modes - {Mode.SEPARATE} else "move"


def frame_indices(steps: Sequence[Step], max_frames: int = MAX_FRAMES) -> list[int]:
    """The steps to animate, at most max_frames (>= 1): both sides of every relocation (evenly thinned if they
    alone are too many), the rest evenly spread from the first step to the last."""
    events = sorted({k + side for k in _relocations(steps) for side in (0, 1)})
    if len(events) >= max_frames:
        return [events[k] for k in _spread(len(events), max_frames)]
    return sorted(set(events) | set(_spread(len(steps), max_frames - len(events))))


class _Frame:
    """The moving artists of the animation: the object, its fingers, the finger forces, the contacts, a caption."""

    def __init__(self, ax: Axes, problem: Problem) -> None:
        self.ax = ax
        self.problem = problem
        view = max(np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()))
        self.force_scale = FORCE_VIEW_FRACTION * float(view) / problem.gravity
        self.body = PolygonPatch(problem.obj.posed(problem.start), closed=True, facecolor=PATH_COLOUR,
                                 edgecolor="black", alpha=0.45, zorder=3)
        ax.add_patch(self.body)
        self.contacts = ax.scatter(np.empty(0), np.empty(0), s=22, zorder=5, edgecolors="black", linewidths=0.5)
        self.fingers = ax.scatter(np.empty(0), np.empty(0), s=18, color=FINGER_COLOUR, zorder=6,
                                  edgecolors="black", linewidths=0.5)
        self.arrows: list[FancyArrowPatch] = []
        self.caption = ax.figure.text(0.02, 0.02, "", fontsize=8, va="bottom", ha="left")

    def show(self, steps: Sequence[Step], k: int) -> None:
        """Update the artists to step k."""
        step = steps[k]
        self.body.set_xy(self.problem.obj.posed(step.q))
        points, forces = _finger_world(step)
        self.fingers.set_offsets(points)
        self._show_arrows(points, forces)
        self._show_contacts(step.env_contacts)
        modes = " ".join(c.mode for c in step.env_contacts) or "none"
        self.caption.set_text(f"step {k}/{len(steps) - 1}  {step_event(steps, k)}\nenv: {modes}")

    def _show_arrows(self, points: np.ndarray, forces: np.ndarray) -> None:
        """Replace the force arrows: each starts at its finger point and points along the force."""
        for arrow in self.arrows:
            arrow.remove()
        self.arrows = [FancyArrowPatch(tuple(p), tuple(p + f * self.force_scale), arrowstyle="-|>",
                                       mutation_scale=8, color=FINGER_COLOUR, linewidth=1.5, zorder=6)
                       for p, f in zip(points, forces) if np.linalg.norm(f) > 0.0]
        for arrow in self.arrows:
            self.ax.add_patch(arrow)

    def _show_contacts(self, contacts: Sequence[EnvContact]) -> None:
        """Move the environment contact dots and colour them by mode."""
        self.contacts.set_offsets(np.array([c.p for c in contacts]).reshape(-1, 2))
        self.contacts.set_facecolors([MODE_COLOURS[c.mode] for c in contacts])


def _new_figure(figsize: tuple[float, float], dpi: float,
                rect: tuple[float, float, float, float] = AXES_RECT) -> tuple[Figure, Axes]:
    """A figure on the Agg canvas with one equal-aspect axes at rect (figure fractions)."""
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes(rect)
    ax.set_aspect("equal")
    return fig, ax


def _set_view(ax: Axes, problem: Problem, extra_points: np.ndarray | None = None) -> None:
    """Limit the view to the sampling box grown by VIEW_MARGIN, the start and goal outlines and extra_points,
    widened to the axes' shape; the obstacles are clipped to it, however far they reach."""
    box = problem.bounds[:2]
    margin = VIEW_MARGIN * float(np.max(box[:, 1] - box[:, 0]))
    points = [box.T - margin, box.T + margin, _outline_points(problem, [problem.start, problem.goal])]
    if extra_points is not None:
        points.append(np.asarray(extra_points, dtype=float).reshape(-1, 2))
    points = np.concatenate(points)
    lows, highs = points.min(axis=0), points.max(axis=0)
    centre, half = (lows + highs) / 2.0, (highs - lows) / 2.0
    position = ax.get_position(original=True)
    shape = np.array([position.width * ax.figure.get_figwidth(), position.height * ax.figure.get_figheight()])
    half = shape * float(np.max(half / shape))
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])


def _outline_points(problem: Problem, poses: Sequence) -> np.ndarray:
    """The world vertices of the object at each pose, stacked."""
    return np.concatenate([problem.obj.posed(q) for q in poses]).reshape(-1, 2)


def _draw_obstacles(ax: Axes, problem: Problem) -> None:
    """The obstacles, filled grey."""
    if problem.obstacles:
        ax.add_collection(PolyCollection([o.vertices for o in problem.obstacles], facecolors=OBSTACLE_FACE,
                                         edgecolors=OBSTACLE_EDGE, linewidths=0.8, zorder=1))


def _draw_workspaces(ax: Axes, problem: Problem) -> None:
    """Each finger's workspace as a light blue box labelled with the finger."""
    for k, (xmin, ymin, xmax, ymax) in enumerate(problem.fingers.workspaces or ()):
        ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor=WORKSPACE_COLOUR, alpha=0.35,
                               edgecolor="tab:blue", linewidth=1.0, zorder=0,
                               label="finger workspaces" if k == 0 else None))
        ax.text(xmin + 0.03 * (xmax - xmin), ymax - 0.03 * (ymax - ymin), f"finger {k}", color="tab:blue",
                fontsize=9, ha="left", va="top", zorder=2)


def _draw_bounds(ax: Axes, problem: Problem) -> None:
    """The x-y sampling box, dashed."""
    (xmin, xmax), (ymin, ymax) = problem.bounds[:2]
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, linestyle="--", linewidth=1.0,
                           edgecolor="black", zorder=2, label="sampling bounds"))


def _draw_start_goal(ax: Axes, problem: Problem, labels: bool, alpha: float = 1.0,
                     end: Sequence[float] | None = None) -> None:
    """The object at the start (green, solid) and the goal (red, dashed), labelled "S" and "G" if labels; given
    a plan's last pose `end`, that pose too (purple, dash-dotted), and the goal where the goal region is nearest to
    it along the free axes (goal_for: with a free axis the nominal goal is just one point of the region)."""
    goal = problem.goal if end is None else problem.goal_for(end)
    outlines = [(problem.start, START_COLOUR, "-", "start"), (goal, GOAL_COLOUR, "--", "goal")]
    if end is not None:
        outlines.append((end, END_COLOUR, "-.", "end of the plan"))
    for q, colour, style, name in outlines:
        ax.add_patch(PolygonPatch(problem.obj.posed(q), closed=True, fill=False, edgecolor=colour, linestyle=style,
                                  linewidth=2.0, alpha=alpha, zorder=4, label=name))
    if labels:
        for xy, text, colour in zip(_label_positions(problem), "SG", (START_COLOUR, GOAL_COLOUR)):
            ax.annotate(text, xy, xytext=(0, 2), textcoords="offset points", color=colour, fontsize=14,
                        fontweight="bold", ha="center", va="bottom", zorder=5)


def _label_positions(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Where "S" and "G" go: above the middle of the start and goal outlines, pushed apart sideways when they
    nearly coincide."""
    spots = []
    for q in (problem.start, problem.goal):
        outline = problem.obj.posed(q)
        spots.append(np.array([outline[:, 0].min() + outline[:, 0].max(), 2.0 * outline[:, 1].max()]) / 2.0)
    start, goal = spots
    apart = 0.25 * float(np.ptp(problem.obj.vertices[:, 0]))
    if np.linalg.norm(goal - start) < apart:
        start[0] -= apart
        goal[0] += apart
    return start, goal


def _draw_forbidden_edges(ax: Axes, problem: Problem) -> None:
    """The edges no finger may touch, thick orange on the start outline."""
    forbidden = list(problem.fingers.forbidden_edges)
    if not forbidden:
        return
    starts = se2.to_world_arrays(problem.start, problem.obj.edge_starts[forbidden])
    ends = se2.to_world_arrays(problem.start, problem.obj.edge_ends[forbidden])
    ax.add_collection(LineCollection(np.stack([starts, ends], axis=1), colors=FORBIDDEN_COLOUR, linewidths=4.0,
                                     zorder=5, label="forbidden finger edges"))


def _draw_tree(ax: Axes, poses: np.ndarray, parents: np.ndarray, alpha: float) -> None:
    """Tree nodes as points and parent-child edges as thin lines, in x-y."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    parents = np.asarray(parents, dtype=int)
    children = np.flatnonzero(parents >= 0)
    segments = np.stack([poses[parents[children], :2], poses[children, :2]], axis=1)
    ax.add_collection(LineCollection(segments, colors=TREE_COLOUR, linewidths=0.7, alpha=alpha, zorder=2,
                                     label="tree"))
    ax.scatter(poses[:, 0], poses[:, 1], s=6, color=TREE_COLOUR, alpha=alpha, zorder=2)


def _relocations(steps: Sequence[Step]) -> list[int]:
    """The steps k after which the fingers change at the same pose."""
    return [k for k, (a, b) in enumerate(zip(steps, steps[1:])) if a.q == b.q and a.finger_key() != b.finger_key()]


def _draw_path_outlines(ax: Axes, problem: Problem, steps: Sequence[Step]) -> None:
    """The object along the path: solid at relocations, faint (at most MAX_FAINT_OUTLINES) in between, and the
    path of its origin."""
    relocations = _relocations(steps)
    solid = {k + side for k in relocations for side in (0, 1)}
    others = [k for k in range(len(steps)) if k not in solid]
    faint = [others[k] for k in _spread(len(others), MAX_FAINT_OUTLINES)]
    ax.add_collection(PolyCollection([problem.obj.posed(steps[k].q) for k in faint], facecolors="none",
                                     edgecolors=PATH_COLOUR, linewidths=0.8, alpha=0.3, zorder=3, label="path"))
    if relocations:
        ax.add_collection(PolyCollection([problem.obj.posed(steps[k].q) for k in relocations], facecolors="none",
                                         edgecolors=PATH_COLOUR, linewidths=1.6, zorder=3,
                                         label="finger relocation"))
    origins = np.array([s.q[:2] for s in steps])
    ax.plot(origins[:, 0], origins[:, 1], color=PATH_COLOUR, linewidth=0.8, linestyle=":", zorder=3)


def _draw_start_fingers(ax: Axes, problem: Problem) -> None:
    """Red dots where the task's start.fingers touch the object at the start, each with its finger's index."""
    if not problem.start_fingers:
        return
    points = se2.to_world_arrays(problem.start, np.array([(x, y) for _, x, y in problem.start_fingers]))
    ax.scatter(points[:, 0], points[:, 1], s=30, color=FINGER_COLOUR, edgecolors="black", linewidths=0.5,
               zorder=6, label="start fingers")
    for k, (x, y) in enumerate(points):
        ax.annotate(str(k), (x, y), xytext=(4, 4), textcoords="offset points", color=FINGER_COLOUR, fontsize=9,
                    zorder=6)


def _draw_new_fingers(ax: Axes, steps: Sequence[Step]) -> None:
    """Red dots where fingers are placed: the first fingers and the new ones at each relocation."""
    placed = [steps[0]] + [steps[k + 1] for k in _relocations(steps)]
    points = np.concatenate([_finger_world(s)[0] for s in placed])
    ax.scatter(points[:, 0], points[:, 1], s=25, color=FINGER_COLOUR, edgecolors="black", linewidths=0.5,
               zorder=6, label="new finger contacts")


def _finger_world(step: Step) -> tuple[np.ndarray, np.ndarray]:
    """The step's finger points and forces (normal * n + tangential * t) in the world frame."""
    if not step.fingers:
        return np.empty((0, 2)), np.empty((0, 2))
    points = se2.to_world_arrays(step.q, np.array([f.p for f in step.fingers]))
    normals = np.array(se2.rotate(step.q[2], [f.n for f in step.fingers]))
    tangents = np.column_stack([normals[:, 1], -normals[:, 0]])
    forces = np.array([f.force for f in step.fingers])
    return points, forces[:, :1] * normals + forces[:, 1:] * tangents


def _spread(count: int, limit: int) -> list[int]:
    """At most limit indices into range(count), evenly spread, first and last included."""
    return sorted(set(np.linspace(0, count - 1, min(count, limit)).round().astype(int).tolist()))


def _add_legend(ax: Axes) -> None:
    """The legend of the labelled artists, below the axes so that it hides nothing."""
    ax.figure.legend(*ax.get_legend_handles_labels(), loc="lower center", ncols=4, fontsize=8, frameon=False)


def _add_mode_legend(ax: Axes) -> None:
    """The environment contact colours by mode, at the bottom right beside the caption."""
    handles = [Line2D([], [], marker="o", linestyle="none", markerfacecolor=colour, markeredgecolor="black",
                      markersize=5, label=mode) for mode, colour in MODE_COLOURS.items()]
    ax.figure.legend(handles=handles, loc="lower right", ncols=2, fontsize=7, frameon=False,
                     title="contact modes", title_fontsize=7)
