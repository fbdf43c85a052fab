"""Reading a task file's values key by key: typed readers that raise Fault(key, text) for the first fault.

Numbers may be integers or floats (booleans are not numbers); NaN is rejected everywhere, inf only where allowed,
and every finite number must lie within ±MAX_MAGNITUDE. A table's unknown key is a fault that suggests the closest
known one.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

import numpy as np

MAX_MAGNITUDE = 1e6
"""Every finite number in a task file lies within ±MAX_MAGNITUDE: beyond it the mechanics overflow."""


class Fault(Exception):
    """A fault at a key, before the file name is known to the raiser."""

    def __init__(self, key: str, text: str) -> None:
        super().__init__(f"{key}: {text}")
        self.key = key
        self.text = text


def join(prefix: str, name: str) -> str:
    """The dotted key of name inside the table at prefix."""
    return f"{prefix}.{name}" if prefix else name


def check_keys(table: dict, prefix: str, known: tuple[str, ...]) -> None:
    """Raise a fault for the first key of table that is not known, suggesting the closest known key."""
    for name in table:
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (known keys: {', '.join(known)})"
            raise Fault(join(prefix, name), f"unknown key{hint}")


def require(table: dict, prefix: str, name: str) -> Any:
    """The value of a required key."""
    if name not in table:
        raise Fault(join(prefix, name), "missing required key")
    return table[name]


def type_name(value: Any) -> str:
    """How a TOML value's type reads in an error message."""
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
             dict: "a table"}
    return names.get(type(value), f"a {type(value).__name__}")


def _typed(value: Any, key: str, kind: type, expected: str) -> Any:
    """value, which must be of the kind (a Fault saying what was expected otherwise)."""
    if not isinstance(value, kind):
        raise Fault(key, f"expected {expected}, got {type_name(value)}")
    return value


def as_table(value: Any, key: str) -> dict:
    """value, which must be a TOML table."""
    return _typed(value, key, dict, "a table")


def as_list(value: Any, key: str) -> list:
    """value, which must be a TOML array."""
    return _typed(value, key, list, "an array")


def as_string(value: Any, key: str) -> str:
    """value, which must be a string."""
    return _typed(value, key, str, "a string")


def as_bool(value: Any, key: str) -> bool:
    """value, which must be a boolean."""
    return _typed(value, key, bool, "a boolean (true or false)")


def as_int(value: Any, key: str) -> int:
    """value, which must be an integer (not a boolean, not a float)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise Fault(key, f"expected an integer, got {type_name(value)}")
    return value


def as_number(value: Any, key: str, allow_inf: bool = False) -> float:
    """value as a float: an integer or float, never a boolean or NaN; inf only when allowed."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise Fault(key, f"expected a number, got {type_name(value)}")
    try:
        number = float(value)
    except OverflowError:
        digits = len(str(abs(value)))
        raise Fault(key, f"must be within ±{MAX_MAGNITUDE:g}, got an integer of {digits} digits") from None
    if math.isnan(number):
        raise Fault(key, "NaN is not allowed")
    if math.isinf(number) and not allow_inf:
        raise Fault(key, "must be finite")
    if math.isfinite(number) and abs(number) > MAX_MAGNITUDE:
        raise Fault(key, f"must be within ±{MAX_MAGNITUDE:g}, got {number:g}")
    return number


def as_vector(value: Any, key: str, length: int, allow_inf: bool = False) -> np.ndarray:
    """An array of exactly length numbers."""
    items = as_list(value, key)
    if len(items) != length:
        raise Fault(key, f"expected {length} numbers, got {len(items)}")
    return np.array([as_number(item, f"{key}[{i}]", allow_inf) for i, item in enumerate(items)])


def as_points(value: Any, key: str) -> np.ndarray:
    """An (N, 2) array of [x, y] points, N >= 3."""
    items = as_list(value, key)
    if len(items) < 3:
        raise Fault(key, f"a polygon needs at least 3 vertices, got {len(items)}")
    return np.array([as_vector(item, f"{key}[{i}]", 2) for i, item in enumerate(items)])
