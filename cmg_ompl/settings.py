"""The parameters of a run, each declared once: the time limit and the planner in `Limits`, the planner's own in
`Settings`; each with its default, range, meaning and command-line flag.

From these declarations come `Settings.validated()`, the `cmg-ompl plan` and `sweep` flags (`add_arguments`,
`given`), `CMGPlanner`'s attributes (one per field) and docs/parameters.md's table (`markdown_table`). `resolve` is
the one rule for the values a run uses: a value given (argument or flag) wins over the task file's `[planner]`
value, which wins over the default.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields
from numbers import Integral, Real
from typing import Any, Callable, Mapping, Protocol

from .qp import DEFAULT_SOLVER, DIRECT_SOLVERS
from .restarts import SCHEDULES


@dataclass(frozen=True)
class Interval:
    """Finite numbers from low to high (an infinite end is no bound), each end open or closed; `integer` asks for
    an int, `or_none` admits None too. Booleans are no numbers here."""

    low: float
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    or_none: bool = False

    def contains(self, value: Any) -> bool:
        """Whether value lies in the interval (or is None where None is admitted)."""
        if value is None:
            return self.or_none
        if isinstance(value, bool) or not isinstance(value, Integral if self.integer else Real):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return (isinstance(value, Integral) or math.isfinite(value)) and above and below

    def __str__(self) -> str:
        if math.isinf(self.high):
            bounds = f"{'>' if self.low_open else '>='} {self.low:g}"
        else:
            bounds = f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"
        return f"{'None or ' if self.or_none else ''}{'integer ' if self.integer else ''}{bounds}"

    def parse(self, text: str) -> int | float:
        """A command-line value in the interval, or argparse.ArgumentTypeError."""
        kind = "an integer" if self.integer else "a number"
        try:
            value = int(text) if self.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        if not self.contains(value):
            raise argparse.ArgumentTypeError(f"{text} is out of range: {self}")
        return value

    def argparse_options(self, default: Any) -> dict[str, Any]:
        """The add_argument keywords that parse a value in the interval."""
        return {"type": self.parse, "metavar": "N" if self.integer else "X"}


@dataclass(frozen=True)
class Choice:
    """One of the given strings; `text`, when given, describes them in place of their list. `others`, when given,
    lists further strings, asked only for a value not among the options (it may be slow: qpsolvers' backends)."""

    options: tuple[str, ...]
    text: str = ""
    others: Callable[[], tuple[str, ...]] | None = None

    def contains(self, value: Any) -> bool:
        """Whether value is one of the options (or of the others)."""
        return isinstance(value, str) and (value in self.options or self.others is not None and value in self.others())

    def parse(self, text: str) -> str:
        """A command-line value that contains() admits, or argparse.ArgumentTypeError."""
        if not self.contains(text):
            known = dict.fromkeys(self.options + self.others())
            raise argparse.ArgumentTypeError(f"{text!r} is not {self}; installed: {', '.join(known)}")
        return text

    def __str__(self) -> str:
        return self.text or ", ".join(f'"{option}"' for option in self.options)

    def argparse_options(self, default: Any) -> dict[str, Any]:
        """The add_argument keywords that accept one of the options (or of the others)."""
        accepted = {"choices": self.options} if self.others is None else {"type": self.parse}
        return {**accepted, "metavar": "NAME"}


@dataclass(frozen=True)
class Switch:
    """True or False; its flag (--name for a default of False, --no-name for True) sets the other value."""

    def contains(self, value: Any) -> bool:
        """Whether value is a boolean."""
        return isinstance(value, bool)

    def __str__(self) -> str:
        return "true or false"

    def argparse_options(self, default: Any) -> dict[str, Any]:
        """The add_argument keywords of a flag without a value that stores the opposite of the default."""
        return {"action": "store_const", "const": not default}


@dataclass(frozen=True)
class Param:
    """How one Settings field is checked, set from the command line and documented."""

    range: Interval | Choice | Switch
    flag: str
    meaning: str


def _param(default: Any, range_: Interval | Choice | Switch, flag: str, meaning: str) -> Any:
    """A Settings field: its default and its Param in the field's metadata."""
    return field(default=default, metadata={"param": Param(range_, flag, meaning)})


def _qpsolvers_backends() -> tuple[str, ...]:
    """The backends qpsolvers finds installed; importing it takes most of a second, hence only on demand."""
    import qpsolvers

    return tuple(qpsolvers.available_solvers)


DEFAULT_TIME_LIMIT = 60.0
"""Seconds: the time limit of a run whose task file and caller set none."""

MAX_TIME_LIMIT = 1e6
"""Seconds; OMPL's timed termination condition overflows near 9.2e9 s and then stops the planner at once."""

PLANNER_NAMES = ("rrt", "random-tree")
"""The planners by name (api.PLANNERS): Algorithm 1, the contact-mode guided RRT, and Algorithm 2, the random tree."""


@dataclass(frozen=True)
class Limits:
    """What bounds a run and which planner grows it: the parameters of a run that are not the planner's own."""

    time_limit: float = _param(DEFAULT_TIME_LIMIT, Interval(0.0, MAX_TIME_LIMIT, low_open=True), "--time-limit",
                               "Seconds for the search and the simplification of its path together (a task file's "
                               "time_limit replaces the default).")
    planner: str = _param("rrt", Choice(PLANNER_NAMES), "--planner",
                          "Which planner grows the tree: rrt, Algorithm 1, the contact-mode guided RRT "
                          "(CMGPlanner); random-tree, Algorithm 2, every node extended toward each sample "
                          "(CMGRandomTree).")


_SOLVERS = Choice(DIRECT_SOLVERS, '"daqp", "proxqp", "quadprog" or another installed qpsolvers backend',
                  _qpsolvers_backends)


@dataclass(frozen=True)
class Settings:
    """The planner's parameters; one set serves every problem."""

    seed: int = _param(0, Interval(0, integer=True), "--seed",
                       "Seeds the planner's own `numpy.random.Generator`.")
    goal_bias: float = _param(0.75, Interval(0.0, 1.0), "--goal-bias",
                              "Probability of extending toward the goal (1 − p in paper §V-A).")
    goal_expansion: str = _param("greedy", Choice(("greedy", "nearest")), "--goal-expansion",
                                 "Start goal extensions at the goal-closest node not yet extended (greedy, as the "
                                 "original code) or at the nearest node.")
    w_r: float = _param(1.0, Interval(0.0, 10.0, low_open=True), "--w-r",
                        "Rotation weight of the distance ‖Δxy‖ + w_r·|Δθ| (paper eq. 8); CMGPlanner refuses an SE(2) "
                        "space of another rotation weight, so build it with `make_setup(problem, w_r=...)`.")
    h: float = _param(0.2, Interval(0.0, 1.0, low_open=True), "--h",
                      "Length of one forward-integration step, Euclidean in (vx, vy, ω).")
    max_nodes: int = _param(200, Interval(1, integer=True), "--max-nodes",
                            "Extension nodes before the planner gives up (a task file's max_nodes replaces the "
                            "default); waypoint nodes do not count.")
    max_steps_factor: int = _param(10, Interval(1, integer=True), "--max-steps-factor",
                                   "Integration steps allowed per h of distance to the sample.")
    relocation_attempts: int = _param(10, Interval(1, integer=True), "--relocation-attempts",
                                      "CHANGE-MANIP-CONTACT tries per extension.")
    waypoints: int = _param(2, Interval(0, integer=True), "--waypoints",
                            "Intermediate poses of each new edge that become nodes too.")
    solver: str = _param(DEFAULT_SOLVER, _SOLVERS, "--solver", "The QP backend.")
    stability_margin_min: float | None = _param(None, Interval(0.0, or_none=True), "--stability-margin-min",
                                                "Least stability margin (in object weights) each motion step of a new "
                                                "node must reach (0: report the margins only; None: not computed).")
    relocation_candidates: int = _param(1, Interval(1, integer=True), "--relocation-candidates",
                                        "Finger sets CHANGE-MANIP-CONTACT compares by stability margin (1: keep the "
                                        "first that works).")
    min_tracking: float = _param(0.9, Interval(-1.0, 1.0), "--min-tracking",
                                 "Least cosine between a step's twist and the motion its mode allows toward the "
                                 "target (-1: the paper's rule).")
    restarts: bool = _param(True, Switch(), "--no-restarts",
                            "When a tree reaches its node cap or stalls unsolved and time remains, grow a fresh one "
                            "(False: the paper's single tree, which only its node cap ends).")
    stall_attempts: int | None = _param(150, Interval(1, integer=True, or_none=True), "--stall-attempts",
                                        "With restarts: EXTEND attempts in a row that add no node after which a tree "
                                        "counts as stalled and ends (None: only the node cap ends a tree).")
    restart_schedule: str = _param("luby", Choice(SCHEDULES), "--restart-schedule",
                                   "Node caps and stall limits of the successive trees in units of max_nodes and "
                                   "stall_attempts: luby 1, 1, 2, 1, 1, 2, 4, ... or fixed 1, 1, 1, ...")
    simplify: bool = _param(True, Switch(), "--no-simplify",
                            "Shorten the plan after the search by contact-aware shortcuts (cmg_ompl.simplify) within "
                            "the same time limit; they add no failure to the plan.")

    def validated(self) -> Settings:
        """Self, or ValueError naming the first parameter outside its declared range, its value and the range."""
        return _validated(self, PARAMS)


def _validated(value: Any, params: dict[str, Param]) -> Any:
    """value (Limits or Settings), or ValueError naming its first field outside its declared range."""
    for name, param in params.items():
        field_value = getattr(value, name)
        if not param.range.contains(field_value):
            raise ValueError(f"planner parameter {name} = {field_value!r} is out of its range: {param.range}")
    return value


PARAMS: dict[str, Param] = {f.name: f.metadata["param"] for f in fields(Settings)}
"""Every planner parameter's declaration by name, in the order of Settings."""

LIMITS: dict[str, Param] = {f.name: f.metadata["param"] for f in fields(Limits)}
"""The declarations of the time limit and the planner choice, in the order of Limits."""

ALL_PARAMS: dict[str, Param] = {**LIMITS, **PARAMS}
"""Every parameter of a run: the table of docs/parameters.md, the flags of `cmg-ompl plan`."""

DEFAULTS: dict[str, Any] = {f.name: f.default for f in (*fields(Limits), *fields(Settings))}
"""Every parameter's default by name."""


class TaskLimits(Protocol):
    """What a task file may set of a run (Problem has both): None where it sets nothing."""

    max_nodes: int | None
    time_limit: float | None


def resolve(task: TaskLimits, given: Mapping[str, Any]) -> tuple[Limits, Settings]:
    """The limits and planner parameters a run of task uses: a value in given (an argument or a flag; None: not
    given) first, then the task file's [planner] time_limit and max_nodes, then the defaults. ValueError on a name
    that is no parameter, or a value outside its range."""
    unknown = sorted(set(given) - set(ALL_PARAMS))
    if unknown:
        raise ValueError(f"unknown planner parameter {unknown[0]!r}; known: {', '.join(ALL_PARAMS)}")
    from_task = {"time_limit": task.time_limit, "max_nodes": task.max_nodes}
    values = {name: value for name, value in from_task.items() if value is not None}
    values.update((name, value) for name, value in given.items() if value is not None)
    limits = Limits(**{name: values[name] for name in LIMITS if name in values})
    settings = Settings(**{name: values[name] for name in PARAMS if name in values})
    return _validated(limits, LIMITS), settings.validated()


def _shown(value: Any) -> str:
    """A default as the README and the help show it: strings in double quotes, the rest as repr."""
    return f'"{value}"' if isinstance(value, str) else repr(value)


def help_text(name: str) -> str:
    """A flag's help: what a switch's flag does, or the meaning, range and default of a value."""
    param = ALL_PARAMS[name]
    if isinstance(param.range, Switch):
        return f"Turn {name} {'off' if DEFAULTS[name] else 'on'} (it is {'on' if DEFAULTS[name] else 'off'} by " \
               f"default). {name}: {param.meaning}"
    return f"{param.meaning} Range {param.range}; default {_shown(DEFAULTS[name])}."


def add_arguments(parser: argparse.ArgumentParser, exclude: tuple[str, ...] = ()) -> None:
    """Add the flag of every parameter of ALL_PARAMS but those of `exclude` to parser (type or choices from its
    range); an omitted flag parses as None."""
    for name, param in ALL_PARAMS.items():
        if name in exclude:
            continue
        parser.add_argument(param.flag, dest=name, default=None, help=help_text(name).replace("%", "%%"),
                            **param.range.argparse_options(DEFAULTS[name]))


def given(args: argparse.Namespace) -> dict[str, Any]:
    """The parameters set on the command line by the flags of add_arguments, by name."""
    return {name: getattr(args, name) for name in ALL_PARAMS if getattr(args, name, None) is not None}


def markdown_table() -> str:
    """docs/parameters.md's table: parameter | default | range | CLI flag | meaning, a row per parameter."""
    rows = ["| parameter | default | range | CLI flag | meaning |", "|---|---|---|---|---|"]
    for name, param in ALL_PARAMS.items():
        cells = (f"`{name}`", f"`{_shown(DEFAULTS[name])}`", str(param.range), f"`{param.flag}`", param.meaning)
        rows.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(rows) + "\n"
