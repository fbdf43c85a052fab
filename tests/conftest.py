"""Fixtures shared by the test files: the benchmark problems they use, each loaded once per session."""

from pathlib import Path

import pytest

from cmg_ompl.problem import Problem, load_problem

PROBLEMS_DIR = Path(__file__).resolve().parent.parent / "problems"


def _problem(prefix: str) -> Problem:
    return load_problem(next(PROBLEMS_DIR.glob(f"{prefix}_*.toml")))


@pytest.fixture(scope="session")
def p1() -> Problem:
    return _problem("p1")


@pytest.fixture(scope="session")
def p2() -> Problem:
    return _problem("p2")


@pytest.fixture(scope="session")
def p3() -> Problem:
    return _problem("p3")


@pytest.fixture(scope="session")
def p5() -> Problem:
    return _problem("p5")
