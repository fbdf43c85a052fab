"""An interactive plan viewer: one self-contained HTML file (inline SVG and hand-written JavaScript, no network).

`scene` turns a problem, a plan and the verifier's report into a JSON-ready dict; `page` inlines it with the
template (web/viewer.html, .css, .js, shipped as package data) into the page that `write_html` writes. The page
draws the world in SVG with y up, the object at the current step with a faint trail, fingers as squares of their
size, environment contacts coloured by mode, force arrows (a force of the object's weight is plot.FORCE_VIEW_FRACTION
of the view's larger side, times the page's arrow factor, by default the largest that keeps the plan's median
force under 0.2 of it), a timeline of relocations and failing steps, and a side panel.

Hand-written rather than a plotting library: the page stays a few tens of kilobytes (plotly's inlined script
alone weighs megabytes), draws its first step synchronously (so `chromium --headless --dump-dom` sees it) and
needs nothing beyond the standard library and matplotlib's colour names.

Per finger the panel shows the share of its friction cone, |f_t| / (mu_finger f_n), and of its force limit,
f_n / finger_fn_max, that its force uses (None where undefined: f_n = 0, or no limit).
"""

from __future__ import annotations

import html
import json
import math
import re
from importlib import resources
from os import PathLike

import numpy as np
from matplotlib.colors import to_hex

from . import plot
from .atomic import write_atomic
from .problem import Problem
from .trajectory import EnvContact, FingerContact, Step, Trajectory
from .verifier import Report

SIGNIFICANT = 7
"""Significant digits of the numbers written into the page."""

MODE_LABELS = {"fixed": "sticking", "left": "sliding left", "right": "sliding right", "separate": "separating"}
"""The words the page shows for each contact mode of the file format."""

Tree = tuple[np.ndarray, np.ndarray]
"""An explored tree: node poses (N, 3) and parent indices (N,), -1 for the root."""


def _num(x: float) -> float | None:
    """x rounded to SIGNIFICANT digits; None for an infinite or undefined value (JSON has neither)."""
    x = float(x)
    return float(f"{x:.{SIGNIFICANT}g}") if math.isfinite(x) else None


def _nums(values) -> list[float | None]:
    return [_num(v) for v in np.asarray(values, dtype=float).reshape(-1)]


def _points(array) -> list[list[float | None]]:
    return [_nums(row) for row in np.asarray(array, dtype=float).reshape(-1, 2)]


def _share(used: float, available: float) -> float | None:
    """used / available, None when available is 0 or infinite."""
    return _num(used / available) if 0.0 < available < math.inf else None


def _finger(finger: FingerContact, problem: Problem) -> dict:
    normal, tangential = finger.force
    return {"finger": finger.finger, "p": _nums(finger.p), "n": _nums(finger.n), "fn": _num(normal),
            "ft": _num(tangential), "cone": _share(abs(tangential), problem.fingers.mu * normal),
            "limit": _share(normal, problem.fingers.max_normal_force)}


def _contact(contact: EnvContact) -> dict:
    return {"p": _nums(contact.p), "n": _nums(contact.n), "mode": contact.mode.value, "fn": _num(contact.force[0]),
            "ft": _num(contact.force[1])}


def _step(steps: tuple[Step, ...], k: int, problem: Problem) -> dict:
    step = steps[k]
    margin = {} if step.margin is None else {"margin": _num(step.margin) if math.isfinite(step.margin)
                                             else "unbounded"}
    return {"q": _nums(step.q), "event": plot.step_event(steps, k),
            "fingers": [_finger(f, problem) for f in step.fingers],
            "contacts": [_contact(c) for c in step.env_contacts], **margin}


def _view(problem: Problem, trajectory: Trajectory) -> list[float]:
    """(xmin, ymin, xmax, ymax): the sampling box grown by plot.VIEW_MARGIN, the start, the goal and every pose's
    outline."""
    box = problem.bounds[:2]
    margin = plot.VIEW_MARGIN * float(np.max(box[:, 1] - box[:, 0]))
    poses = [problem.start, problem.goal, *(s.q for s in trajectory.steps)]
    points = np.concatenate([box.T - margin, box.T + margin, *(problem.obj.posed(q) for q in poses)])
    return _nums([*points.min(axis=0), *points.max(axis=0)])


def _tree(tree: Tree | None) -> dict | None:
    if tree is None:
        return None
    poses, parents = tree
    return {"xy": _points(np.asarray(poses, dtype=float).reshape(-1, 3)[:, :2]),
            "parents": np.asarray(parents, dtype=int).tolist()}


def _colours() -> dict:
    """plot's palette as CSS hex colours, so that the page and the pictures agree."""
    return {"obstacle": to_hex(plot.OBSTACLE_FACE), "obstacle_edge": to_hex(plot.OBSTACLE_EDGE),
            "start": to_hex(plot.START_COLOUR), "goal": to_hex(plot.GOAL_COLOUR), "path": to_hex(plot.PATH_COLOUR),
            "finger": to_hex(plot.FINGER_COLOUR), "tree": to_hex(plot.TREE_COLOUR),
            "modes": {mode.value: to_hex(colour) for mode, colour in plot.MODE_COLOURS.items()}}


def scene(problem: Problem, trajectory: Trajectory, report: Report, tree: Tree | None = None) -> dict:
    """Everything the page shows, JSON-ready: the world, the steps with their forces, the stats, the verdict."""
    steps = trajectory.steps
    view = _view(problem, trajectory)
    size = max(view[2] - view[0], view[3] - view[1])
    return {"name": problem.name, "description": problem.description, "plane": problem.plane,
            "weight": _num(problem.gravity), "force_scale": _num(plot.FORCE_VIEW_FRACTION * size / problem.gravity),
            "view": view, "object": _points(problem.obj.vertices),
            "obstacles": [_points(o.vertices) for o in problem.obstacles],
            "start": _nums(problem.start), "goal": _nums(problem.goal),
            "goal_tolerance": _nums(problem.goal_tolerance), "bounds": _nums(problem.bounds[:2].T.reshape(-1)),
            "finger_size": _num(problem.fingers.size), "finger_mu": _num(problem.fingers.mu),
            "finger_fn_max": _num(problem.fingers.max_normal_force), "env_mu": _num(problem.mu),
            "solved": trajectory.solved, "seed": trajectory.seed, "planning_time_s": trajectory.planning_time_s,
            "simplification_time_s": trajectory.simplification_time_s, "stats": trajectory.stats(),
            "verdict": report.verdict, "valid": report.valid, "complete": report.complete,
            "failures": [{"step": f.step, "check": f.check, "reason": f.reason} for f in report.failures],
            "steps": [_step(steps, k, problem) for k in range(len(steps))],
            "mode_labels": MODE_LABELS, "colours": _colours(), "tree": _tree(tree)}


def _asset(name: str) -> str:
    return resources.files("cmg_ompl").joinpath("web", name).read_text(encoding="utf-8")


def page(problem: Problem, trajectory: Trajectory, report: Report, tree: Tree | None = None) -> str:
    """The HTML page: the template with its style, its script and the scene inlined."""
    data = json.dumps(scene(problem, trajectory, report, tree), separators=(",", ":"), allow_nan=False)
    parts = {"title": html.escape(f"{problem.name}: {'solved' if trajectory.solved else 'unsolved'} plan"),
             "style": _asset("viewer.css"), "scene": data.replace("<", "\\u003c"), "script": _asset("viewer.js")}
    return re.sub(r"\{\{(\w+)\}\}", lambda match: parts[match.group(1)], _asset("viewer.html"))


def write_html(problem: Problem, trajectory: Trajectory, path: str | PathLike, report: Report,
               tree: Tree | None = None) -> None:
    """Write the viewer page for the plan to path, atomically."""
    write_atomic(str(path), page(problem, trajectory, report, tree))
