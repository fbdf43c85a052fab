"""cmg_ompl: contact-mode guided sampling-based planning for quasistatic dexterous manipulation in 2D.

The physics (polygons, contacts, modes, mechanics, qp, stability, integrate, search, simplify) imports no OMPL; the
OMPL pieces load on first use.
"""

import tomllib
from importlib import metadata
from pathlib import Path

from .errors import ProblemError
from .problem import Problem, load_problem
from .trajectory import Trajectory, TrajectoryError
from .simplify import simplify  # eager: the function shadows its module's name (the module stays in sys.modules)


def _version() -> str:
    """The installed distribution's version, else (a bare checkout) the one in pyproject.toml."""
    try:
        return metadata.version("cmg-ompl")
    except metadata.PackageNotFoundError:
        with open(Path(__file__).resolve().parent.parent / "pyproject.toml", "rb") as handle:
            return tomllib.load(handle)["project"]["version"]


__version__ = _version()

_LAZY = {"CMGPlanner": "planner", "CMGRandomTree": "planner", "make_setup": "setup", "plan": "api", "PlanResult": "api",
         "verify": "verifier", "Report": "verifier"}

__all__ = ["ProblemError", "Problem", "load_problem", "Trajectory", "TrajectoryError", "simplify", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'cmg_ompl' has no attribute {name!r}")
