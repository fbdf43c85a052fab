"""cmg_ompl: contact-mode guided sampling-based planning for quasistatic dexterous manipulation in 2D.

The physics (polygons, contacts, modes, mechanics, qp, stability, integrate, extender, search, simplification)
imports no OMPL; the OMPL pieces and the verifier load on first use, and so does anything slow to import that a
command may not need (matplotlib, scipy, qpsolvers). The simplifier's module is `simplification`, not `simplify`:
importing a submodule of that name would replace the function `cmg_ompl.simplify` with the module.
"""

from pathlib import Path

from .errors import ProblemError
from .loader import load_problem
from .problem import Problem
from .trajectory import Trajectory, TrajectoryError


def _version() -> str:
    """The installed distribution's version, else (a bare checkout) the one in pyproject.toml."""
    import tomllib
    from importlib import metadata

    try:
        return metadata.version("cmg-ompl")
    except metadata.PackageNotFoundError:
        with open(Path(__file__).resolve().parent.parent / "pyproject.toml", "rb") as handle:
            return tomllib.load(handle)["project"]["version"]


_LAZY = {"CMGPlanner": "planner", "CMGRandomTree": "planner", "make_setup": "setup", "plan": "api", "PlanResult": "api",
         "verify": "verifier", "Report": "verifier", "simplify": "simplification",
         "benchmark": "benchmarking"}

__all__ = ["ProblemError", "Problem", "load_problem", "Trajectory", "TrajectoryError", *_LAZY]


def __getattr__(name: str):
    """The OMPL layer and the verifier on first use, and `__version__` (importlib.metadata costs ~50 ms)."""
    if name == "__version__":
        globals()[name] = version = _version()
        return version
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'cmg_ompl' has no attribute {name!r}")
