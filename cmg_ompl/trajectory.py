"""The plan as a value and as a file: every forward-integration step from the start to the end of the path.

Step k holds the pose, the fingers touching the object, and the environment contacts detected at that pose with
the mode and force of the motion from step k to step k + 1 (for the last step: of holding it still). A finger
relocation is two consecutive steps with the same pose and different fingers; the first of them lists the forces
that hold the object while the released fingers are lifted (zero on those).

File format "cmg-ompl-trajectory/1" (JSON): {"format", "problem", "solved", "seed", "planning_time_s",
"stats": {"trees", "tree_nodes", "path_nodes", "contact_modes_in_path", "distinct_contact_states",
"motion_states", "finger_states", "finger_relocations", "total_turn"}, "steps": [{"q",
"fingers": [{"finger", "p", "n", "force"}], "env_contacts": [{"p", "n", "mode", "force"}]}]}. Finger p and n are
in the object frame, contact p and n in the world frame; a force is (normal, tangential) with the tangent
t = (n_y, -n_x). Optional, when the planner computed stability margins: each motion step's "margin" (in units of
the object's weight, see stability.stability_margin; null: unbounded) and stats "min_stability_margin", their
minimum. "trees" counts the trees the run grew (restarts); "tree_nodes" describes the one that produced the path.
A file without "trees" reads as one tree.
Optional, when the path was simplified (cmg_ompl.simplify): a top-level "simplification_time_s" (not part of
planning_time_s) and stats "unsimplified": {"path_nodes", "contact_modes_in_path", "distinct_contact_states",
"finger_relocations", "steps", "motion_states", "finger_states"} of the raw path (files written before the last two
existed read without them).
Optional: a top-level "step_length", the planner's integration step h that the verifier's step bound follows (a
file without it was planned with the default h).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .modes import Mode

if TYPE_CHECKING:
    from .contacts import Contacts
    from .fingers import Finger

FORMAT = "cmg-ompl-trajectory/1"
UNSIMPLIFIED_KEYS = ("path_nodes", "contact_modes_in_path", "distinct_contact_states", "finger_relocations", "steps",
                     "motion_states", "finger_states")
"""The counts of stats.unsimplified, in the order of Trajectory.path_stats."""
_LATER_KEYS = ("motion_states", "finger_states")
"""Counts of stats.unsimplified that older files lack."""
_DIGITS = 12


@dataclass(frozen=True)
class FingerContact:
    """A finger on the object: index, point and inward normal in the object frame, force (normal, tangential)."""

    finger: int
    p: tuple[float, float]
    n: tuple[float, float]
    force: tuple[float, float]


@dataclass(frozen=True)
class EnvContact:
    """An environment contact in the world frame with its mode and force (normal, tangential)."""

    p: tuple[float, float]
    n: tuple[float, float]
    mode: Mode
    force: tuple[float, float]


@dataclass(frozen=True)
class Step:
    """One pose of the plan with what touches the object there."""

    q: tuple[float, float, float]
    fingers: tuple[FingerContact, ...]
    env_contacts: tuple[EnvContact, ...]
    margin: float | None = None  # stability margin of the motion to the next step, in weights; None: not computed

    def finger_key(self) -> tuple:
        """The finger placements, without forces."""
        return tuple((f.finger, f.p, f.n) for f in self.fingers)

    def mode_key(self) -> tuple:
        """The contact state: modes of the touching contacts and the finger placements."""
        touching = tuple(sorted(c.mode for c in self.env_contacts if c.mode != Mode.SEPARATE))
        return touching, self.finger_key()


@dataclass(frozen=True)
class Trajectory:
    """A plan (or the path to the closest node when unsolved) and its statistics."""

    problem: str
    solved: bool
    seed: int
    planning_time_s: float
    steps: tuple[Step, ...]
    tree_nodes: int
    path_nodes: int
    trees: int = 1
    extra: dict = field(default_factory=dict)
    simplification_time_s: float | None = None  # None: the path was not simplified
    unsimplified: dict | None = None            # the raw path's path_stats, when simplified
    step_length: float | None = None            # the planner's h; None: the default

    @property
    def finger_relocations(self) -> int:
        """Consecutive steps at the same pose with different fingers."""
        return sum(1 for a, b in zip(self.steps, self.steps[1:]) if a.q == b.q and a.finger_key() != b.finger_key())

    @property
    def contact_modes_in_path(self) -> int:
        """Maximal runs of steps with the same touching-contact modes and finger placements."""
        keys = [s.mode_key() for s in self.steps]
        return sum(1 for k, key in enumerate(keys) if k == 0 or key != keys[k - 1])

    @property
    def distinct_contact_states(self) -> int:
        """Distinct pairs (touching-contact modes, finger placements) over all the steps, the rests included (the
        start, the rest before each relocation, the final rest)."""
        return len({s.mode_key() for s in self.steps})

    def motion_keys(self) -> set[tuple]:
        """The contact states (Step.mode_key) of the steps that move the object: whose next pose differs."""
        return {a.mode_key() for a, b in zip(self.steps, self.steps[1:]) if a.q != b.q}

    @property
    def motion_states(self) -> int:
        """Distinct pairs (touching-contact modes, finger placements) over the steps that move the object: the count
        the paper's Table I column "contact modes in path" compares with."""
        return len(self.motion_keys())

    @property
    def finger_states(self) -> int:
        """Distinct finger placements over the steps that move the object (the paper's count for P6)."""
        return len({fingers for _, fingers in self.motion_keys()})

    @property
    def total_turn(self) -> float:
        """The sum of |dtheta| over consecutive steps, each wrapped to [-pi, pi], in radians."""
        return sum(abs(math.remainder(b.q[2] - a.q[2], 2.0 * math.pi)) for a, b in zip(self.steps, self.steps[1:]))

    def path_stats(self) -> dict:
        """The counts that describe the path itself, as stats.unsimplified records them for a raw path."""
        return {"path_nodes": self.path_nodes, "contact_modes_in_path": self.contact_modes_in_path,
                "distinct_contact_states": self.distinct_contact_states,
                "finger_relocations": self.finger_relocations, "steps": len(self.steps),
                "motion_states": self.motion_states, "finger_states": self.finger_states}

    @property
    def min_stability_margin(self) -> float | None:
        """The smallest stability margin over the steps that have one; None when no margins were computed."""
        margins = [s.margin for s in self.steps if s.margin is not None]
        return min(margins) if margins else None

    def stats(self) -> dict:
        """The statistics block of the file ("min_stability_margin" only when margins were computed,
        "unsimplified" only for a simplified path)."""
        margin = self.min_stability_margin
        return {"trees": self.trees, "tree_nodes": self.tree_nodes, "path_nodes": self.path_nodes,
                "contact_modes_in_path": self.contact_modes_in_path,
                "distinct_contact_states": self.distinct_contact_states,
                "motion_states": self.motion_states, "finger_states": self.finger_states,
                "finger_relocations": self.finger_relocations, "total_turn": round(self.total_turn, 4),
                **({} if margin is None else {"min_stability_margin": _margin_value(margin)}),
                **({} if self.unsimplified is None else {"unsimplified": dict(self.unsimplified)}), **self.extra}

    def to_dict(self) -> dict:
        """The JSON-ready dict of the file format."""
        return {"format": FORMAT, "problem": self.problem, "solved": self.solved, "seed": self.seed,
                "planning_time_s": round(self.planning_time_s, 4),
                **({} if self.step_length is None else {"step_length": self.step_length}),
                **({} if self.simplification_time_s is None
                   else {"simplification_time_s": round(self.simplification_time_s, 4)}),
                "stats": self.stats(),
                "steps": [_step_dict(s) for s in self.steps]}

    def to_json(self) -> str:
        """The trajectory file's text."""
        return json.dumps(self.to_dict(), indent=1)

    @staticmethod
    def from_json(text: str, source: str = "<trajectory>") -> "Trajectory":
        """Parse a trajectory file; raises TrajectoryError naming the source, the key and the fault."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise TrajectoryError(f"{source}: (json): {error}") from None
        return _parse(data, source)


class TrajectoryError(ValueError):
    """A malformed trajectory file: the message names the file, the key and the fault."""


def _num(x: float) -> float:
    return round(float(x), _DIGITS) + 0.0


def _pair(v) -> list[float]:
    return [_num(v[0]), _num(v[1])]


def _margin_value(margin: float) -> float | None:
    """A margin as written to the file: null for an unbounded one (JSON has no infinity)."""
    return None if math.isinf(margin) else _num(margin)


def _step_dict(step: Step) -> dict:
    return {"q": [_num(x) for x in step.q],
            "fingers": [{"finger": f.finger, "p": _pair(f.p), "n": _pair(f.n), "force": _pair(f.force)}
                        for f in step.fingers],
            "env_contacts": [{"p": _pair(c.p), "n": _pair(c.n), "mode": c.mode, "force": _pair(c.force)}
                             for c in step.env_contacts],
            **({} if step.margin is None else {"margin": _margin_value(step.margin)})}


def _require(data: dict, key: str, kind, where: str, source: str):
    if not isinstance(data, dict) or key not in data:
        raise TrajectoryError(f"{source}: {where}{key}: missing")
    value = data[key]
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise TrajectoryError(f"{source}: {where}{key}: expected {getattr(kind, '__name__', kind)}, got {value!r}")
    return value


def _vector(data: dict, key: str, length: int, where: str, source: str) -> tuple[float, ...]:
    value = _require(data, key, list, where, source)
    if len(value) != length or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                       and math.isfinite(x) for x in value):
        raise TrajectoryError(f"{source}: {where}{key}: expected {length} finite numbers, got {value!r}")
    return tuple(float(x) for x in value)


def _margin(step: dict, where: str, source: str) -> float | None:
    """A step's optional "margin": a number >= 0, or null for an unbounded margin (read as inf)."""
    if "margin" not in step:
        return None
    if step["margin"] is None:
        return math.inf
    margin = _require(step, "margin", float, where, source)
    if margin < 0.0:
        raise TrajectoryError(f"{source}: {where}margin: expected a number >= 0 or null, got {margin!r}")
    return float(margin)


def _parse(data, source: str) -> Trajectory:
    if not isinstance(data, dict):
        raise TrajectoryError(f"{source}: (top level): expected a JSON object")
    if data.get("format") != FORMAT:
        raise TrajectoryError(f"{source}: format: expected {FORMAT!r}, got {data.get('format')!r}")
    stats = _require(data, "stats", dict, "", source)
    steps_data = _require(data, "steps", list, "", source)
    if not steps_data:
        raise TrajectoryError(f"{source}: steps: the trajectory has no steps")
    steps = []
    for k, s in enumerate(steps_data):
        where = f"steps[{k}]."
        fingers = []
        for j, f in enumerate(_require(s, "fingers", list, where, source)):
            fw = f"{where}fingers[{j}]."
            fingers.append(FingerContact(_require(f, "finger", int, fw, source), _vector(f, "p", 2, fw, source),
                                         _vector(f, "n", 2, fw, source), _vector(f, "force", 2, fw, source)))
        contacts = []
        for j, c in enumerate(_require(s, "env_contacts", list, where, source)):
            cw = f"{where}env_contacts[{j}]."
            name = _require(c, "mode", str, cw, source)
            try:
                mode = Mode(name)
            except ValueError:
                raise TrajectoryError(f"{source}: {cw}mode: expected one of {', '.join(Mode)}, got {name!r}") from None
            contacts.append(EnvContact(_vector(c, "p", 2, cw, source), _vector(c, "n", 2, cw, source), mode,
                                       _vector(c, "force", 2, cw, source)))
        steps.append(Step(_vector(s, "q", 3, where, source), tuple(fingers), tuple(contacts),
                          _margin(s, where, source)))
    known = {"trees", "tree_nodes", "path_nodes", "contact_modes_in_path", "distinct_contact_states",
             "motion_states", "finger_states", "finger_relocations", "total_turn", "min_stability_margin",
             "unsimplified"}
    for key in ("tree_nodes", "path_nodes"):
        _require(stats, key, int, "stats.", source)
    trees = _require(stats, "trees", int, "stats.", source) if "trees" in stats else 1
    return Trajectory(problem=_require(data, "problem", str, "", source),
                      solved=_require(data, "solved", bool, "", source),
                      seed=_require(data, "seed", int, "", source),
                      planning_time_s=_require(data, "planning_time_s", float, "", source),
                      steps=tuple(steps), tree_nodes=stats["tree_nodes"], path_nodes=stats["path_nodes"], trees=trees,
                      extra={k: v for k, v in stats.items() if k not in known},
                      simplification_time_s=(_require(data, "simplification_time_s", float, "", source)
                                             if "simplification_time_s" in data else None),
                      unsimplified=_unsimplified(stats, source),
                      step_length=_step_length(data, source))


def _step_length(data: dict, source: str) -> float | None:
    """The top-level "step_length", when present: a number > 0."""
    if "step_length" not in data:
        return None
    value = _require(data, "step_length", float, "", source)
    if value <= 0.0:
        raise TrajectoryError(f"{source}: step_length: expected a number > 0, got {value!r}")
    return float(value)


def _unsimplified(stats: dict, source: str) -> dict | None:
    """stats.unsimplified, when present: an object of the raw path's counts (UNSIMPLIFIED_KEYS, those of _LATER_KEYS
    optional), each an int."""
    if "unsimplified" not in stats:
        return None
    raw = _require(stats, "unsimplified", dict, "stats.", source)
    return {key: _require(raw, key, int, "stats.unsimplified.", source) for key in UNSIMPLIFIED_KEYS
            if key in raw or key not in _LATER_KEYS}


def fingers_at(fingers: tuple[Finger, ...], forces: np.ndarray | None) -> tuple[FingerContact, ...]:
    """FingerContacts from Finger records and their (k, 2) forces."""
    forces = np.zeros((len(fingers), 2)) if forces is None else np.asarray(forces).reshape(-1, 2)
    return tuple(FingerContact(f.index, tuple(map(float, f.point)), tuple(map(float, f.normal)),
                               tuple(map(float, force))) for f, force in zip(fingers, forces))


def contacts_at(contacts: Contacts, modes: Sequence[Mode], forces: np.ndarray | None) -> tuple[EnvContact, ...]:
    """EnvContacts from a Contacts value, its modes and (n, 2) forces."""
    forces = np.zeros((len(contacts), 2)) if forces is None else np.asarray(forces).reshape(-1, 2)
    return tuple(EnvContact(tuple(map(float, p)), tuple(map(float, n)), m, tuple(map(float, f)))
                 for p, n, m, f in zip(contacts.points, contacts.normals, modes, forces))
