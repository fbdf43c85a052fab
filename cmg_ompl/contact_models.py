"""Contact models: what force a contact can apply (docs/design.md, "Planes and fingers").

A Coulomb point contact with normal n (into the object) and tangent t = (n_y, -n_x) applies f = f_n n + f_t t with
|f_t| <= mu f_n. The planner's QPs write its force as amounts >= 0 of columns (coefficients on n and t): sticking,
f_n, f_t+ and f_t- with the cone row f_t+ + f_t- <= mu f_n; sliding, one column f_n with its friction attached. The
equilibrium LP writes it as amounts >= 0 of the cone's edges n + s mu t. An environment contact is a Coulomb point
contact in its mode; a finger is a FingerModel, today PointFinger: a sticking Coulomb point contact whose normal
force is limited.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .modes import Mode

Column = tuple[float, float, float]
"""A force column as its coefficients (c_n, c_t, c_m): the force c_n n + c_t t at the contact point plus the pure
moment c_m (zero for a point contact; a soft finger's torsional friction would be one)."""

_COLUMNS = {Mode.FIXED: ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)), Mode.SEPARATE: ()}

_GENERATOR_SIGNS = {Mode.FIXED: (1.0, -1.0), Mode.RIGHT: (-1.0,), Mode.LEFT: (1.0,), Mode.SEPARATE: ()}
"""The friction-cone edges n + s mu t a contact's force may combine, by mode: sliding right (+t) pushes back along
-t, so its force lies on the edge n - mu t."""


def coulomb_columns(mode: Mode, mu: float) -> tuple[Column, ...]:
    """A Coulomb contact's force columns: f_n, f_t+, f_t- when fixed, else f_n with its sliding friction (right slides
    along +t, so friction is -mu f_n along t; left +mu f_n), none if separate."""
    if mode == Mode.RIGHT:
        return ((1.0, -mu, 0.0),)
    if mode == Mode.LEFT:
        return ((1.0, mu, 0.0),)
    return _COLUMNS[mode]


def coulomb_generators(normal, mode: Mode, mu: float) -> list[np.ndarray]:
    """The cone edges n + s mu t (s in _GENERATOR_SIGNS[mode]) a Coulomb contact's force combines."""
    t = np.array([normal[1], -normal[0]])
    return [normal + sign * mu * t for sign in _GENERATOR_SIGNS[mode]]


class ConeRow(NamedTuple):
    """One row sum of coefficient * column amount <= bound, the columns counted from the contact's first one;
    limit marks a normal-force limit (a single column f_n with coefficient 1)."""

    entries: tuple[tuple[int, float], ...]
    bound: float
    limit: bool


def coulomb_row(mu: float) -> ConeRow:
    """The sticking cone f_t+ + f_t- - mu f_n <= 0 over the columns f_n, f_t+, f_t-."""
    return ConeRow(((0, -mu), (1, 1.0), (2, 1.0)), 0.0, False)


class FingerModel(ABC):
    """What a finger can push with: its force columns and their rows for the QPs, its cone generators and its
    normal-force limit for the LP. A new finger model is a new subclass (docs/design.md, "Planes and fingers")."""

    @property
    @abstractmethod
    def columns(self) -> tuple[Column, ...]:
        """The finger's force columns."""

    @property
    @abstractmethod
    def rows(self) -> tuple[ConeRow, ...]:
        """The rows G alpha <= h on the finger's columns."""

    @abstractmethod
    def generators(self, normal: np.ndarray) -> list[np.ndarray]:
        """The forces whose nonnegative combinations are the finger's cone, each with normal component 1."""

    @property
    @abstractmethod
    def normal_limit(self) -> float:
        """The largest normal force, the sum of the generator amounts (inf: none)."""


@dataclass(frozen=True)
class PointFinger(FingerModel):
    """A point contact with Coulomb friction mu that sticks, its normal force at most fn_max (inf: unlimited)."""

    mu: float
    fn_max: float

    @property
    def columns(self) -> tuple[Column, ...]:
        return coulomb_columns(Mode.FIXED, self.mu)

    @cached_property
    def rows(self) -> tuple[ConeRow, ...]:
        """The cone row, then f_n <= fn_max when that is finite."""
        cone = coulomb_row(self.mu)
        return (cone, ConeRow(((0, 1.0),), self.fn_max, True)) if math.isfinite(self.fn_max) else (cone,)

    def generators(self, normal: np.ndarray) -> list[np.ndarray]:
        return coulomb_generators(normal, Mode.FIXED, self.mu)

    @property
    def normal_limit(self) -> float:
        return self.fn_max
