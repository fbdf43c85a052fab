"""Fixtures and helpers shared by the test files: the benchmark task files, any of them loaded by name, and the ones
most tests use loaded once per session."""

import json
from pathlib import Path

import pytest

from cmg_ompl.loader import load_problem

from cmg_ompl.problem import Problem

REPO = Path(__file__).resolve().parent.parent
PROBLEMS_DIR = REPO / "problems"
PROBLEM_FILES = sorted(PROBLEMS_DIR.glob("*.toml"))


def problem_file(name: str) -> Path:
    """The benchmark task file with this name ("p7_planar_passage") or this prefix ("p7")."""
    exact = PROBLEMS_DIR / f"{name}.toml"
    return exact if exact.exists() else next(PROBLEMS_DIR.glob(f"{name}_*.toml"))


def timeless(text: str) -> dict:
    """A trajectory file's JSON without the run's times (planning, simplification)."""
    data = json.loads(text)
    data.pop("planning_time_s")
    data.pop("simplification_time_s", None)
    return data


def load_benchmark(name: str) -> Problem:
    """The benchmark problem with this name or prefix (problem_file), freshly loaded."""
    return load_problem(problem_file(name))


@pytest.fixture(scope="session")
def p1() -> Problem:
    return load_benchmark("p1")


@pytest.fixture(scope="session")
def p2() -> Problem:
    return load_benchmark("p2")


@pytest.fixture(scope="session")
def p3() -> Problem:
    return load_benchmark("p3")


@pytest.fixture(scope="session")
def p5() -> Problem:
    return load_benchmark("p5")
