"""Loading a task: the TOML file read, its schema checked (problem.build_problem), then whether the task can start
and end (admissible): the start clear of the obstacles and at rest, a goal region with a free pose, a goal at rest
near a support. A faulty task raises ProblemError("<file>: <key>: <fault>")."""

from __future__ import annotations

import tomllib
import warnings
from os import PathLike
from pathlib import Path

from . import admissible
from .errors import ProblemError, ProblemWarning
from .problem import Problem, build_problem

FAULTS = (("start.q", admissible.clearance_fault), ("start.q", admissible.start_fault),
          ("goal.q", admissible.goal_fault), ("goal.at_rest", admissible.rest_fault))
"""The admissibility checks in the order they run, each with the key its fault names."""


def load_problem(path: str | PathLike[str]) -> Problem:
    """Read and validate a TOML task file; raises ProblemError("<file>: <key>: <fault>"), and warns (ProblemWarning,
    "<file>: <key>: <note>") of what is valid but likely a slip."""
    source = str(path)
    try:
        with Path(path).open("rb") as stream:
            data = tomllib.load(stream)
    except OSError as exc:
        raise ProblemError(f"{source}: (file): cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ProblemError(f"{source}: (file): not UTF-8 text: {exc.reason}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{source}: (toml): {exc}") from exc
    problem = parse_problem(data, source)
    note = admissible.origin_note(problem)
    if note is not None:
        warnings.warn(ProblemWarning(f"{source}: object: {note}"), stacklevel=2)
    return problem


def parse_problem(data: dict, source: str) -> Problem:
    """Validate a parsed task file (a dict as tomllib returns it): its schema, then the checks of FAULTS; source names
    the file in error messages."""
    problem = build_problem(data, source)
    for key, fault in FAULTS:
        text = fault(problem)
        if text is not None:
            raise ProblemError(f"{source}: {key}: {text}")
    return problem
