"""Planner configurations of `cmg-ompl benchmark`, written as OMPL names with settings: `cmg`, `RRT[range=0.2]`,
`RRTConnect[range=0.5,goal_bias=0.1]`, `cmg[goal_bias=0.5]`.

A setting `key=value` of an OMPL planner calls its setter `setKey` (`goal_bias` -> `setGoalBias`); one of CMG is a
planner parameter (settings.PARAMS). Names match without regard to case; a configuration is named by the canonical
spelling with its settings, and that name is the planner's name in the log and the database.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Any

CMG = "CMG"

OMPL_PLANNERS = ("RRT", "RRTConnect", "RRTstar", "InformedRRTstar", "KPIECE1", "BKPIECE1", "LBKPIECE1", "PRM",
                 "PRMstar", "FMT", "BITstar")
"""The OMPL geometric planners a configuration may name."""

KNOWN = (CMG, *OMPL_PLANNERS)

DEFAULT_PLANNERS = "cmg,RRT[range=0.2],RRTConnect[range=0.2],RRT[range=0.5],RRTConnect[range=0.5]"
"""CMG and the strongest tuned baselines of docs/baselines.md: a range of 0.2 solved P1 best, 0.5 P7."""

RUNS = 10
TIME_LIMIT = 10.0
MEMORY_LIMIT = 4096.0
"""The defaults of a benchmark: runs per configuration and task, seconds and MB (OMPL's default) per run."""

_ITEM = r"\s*([A-Za-z][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*(?:,|$)"


class ConfigError(ValueError):
    """A planner list that names an unknown planner or setting, or a bad value."""


@dataclass(frozen=True)
class Config:
    """One planner configuration: the planner (a name of KNOWN) and its settings in the order given."""

    planner: str
    settings: tuple[tuple[str, Any], ...] = ()

    @property
    def name(self) -> str:
        """'RRT[range=0.2]', 'CMG'."""
        if not self.settings:
            return self.planner
        return f"{self.planner}[{','.join(f'{key}={_shown(value)}' for key, value in self.settings)}]"

    @property
    def is_cmg(self) -> bool:
        return self.planner == CMG


def _shown(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else f"{value:g}" if isinstance(value, float) else str(value)


def setter_name(key: str) -> str:
    """The OMPL setter of a setting: 'goal_bias' -> 'setGoalBias'."""
    return "set" + "".join(part[:1].upper() + part[1:] for part in key.split("_"))


def parse_configs(text: str) -> list[Config]:
    """The configurations of a comma-separated list (commas inside [...] separate settings); ConfigError names the
    first fault and lists the known planners."""
    configs, position = [], 0
    text = text.strip()
    while position < len(text):
        match = re.compile(_ITEM).match(text, position)
        if match is None or match.end() == position:
            raise ConfigError(f"cannot read planner list {text!r} at {text[position:]!r}; "
                              f"expected e.g. {DEFAULT_PLANNERS}")
        configs.append(_config(match.group(1), match.group(2)))
        position = match.end()
    if not configs:
        raise ConfigError(f"empty planner list; known planners: {', '.join(KNOWN)}")
    names = [c.name for c in configs]
    repeated = next((n for n in names if names.count(n) > 1), None)
    if repeated:
        raise ConfigError(f"planner configuration {repeated} is given twice")
    return configs


def _config(name: str, settings_text: str | None) -> Config:
    planner = next((known for known in KNOWN if known.lower() == name.lower()), None)
    if planner is None:
        raise ConfigError(f"unknown planner {name!r}; known planners: {', '.join(KNOWN)}")
    settings = []
    for item in (settings_text or "").split(","):
        if not item.strip() and settings_text is not None and settings_text.strip():
            raise ConfigError(f"{name}[{settings_text}]: empty setting")
        if not item.strip():
            continue
        key, equals, value = (part.strip() for part in item.partition("="))
        if not equals or not key or not value:
            raise ConfigError(f"{name}[{settings_text}]: expected key=value, got {item.strip()!r}")
        settings.append((key, _cmg_value(key, value) if planner == CMG else _ompl_value(planner, key, value)))
    if planner == CMG:
        _check_cmg(dict(settings))
    return Config(planner, tuple(settings))


def _cmg_value(key: str, text: str) -> Any:
    """A CMG planner parameter's value, parsed and checked by its declaration (settings.PARAMS)."""
    import argparse

    from .settings import PARAMS, Switch

    if key not in PARAMS or key == "seed":
        known = ", ".join(k for k in PARAMS if k != "seed")
        raise ConfigError(f"cmg has no setting {key!r} (the seed is the run number); known: {known}")
    declared = PARAMS[key].range
    if isinstance(declared, Switch):
        if text.lower() not in ("true", "false"):
            raise ConfigError(f"cmg[{key}={text}]: expected true or false")
        return text.lower() == "true"
    if text.lower() == "none" and declared.contains(None):
        return None
    try:
        return declared.parse(text)
    except argparse.ArgumentTypeError as error:
        raise ConfigError(f"cmg[{key}={text}]: {error}") from None


def _check_cmg(values: dict[str, Any]) -> None:
    from .settings import Settings

    try:
        replace(Settings(), **values).validated()
    except ValueError as error:
        raise ConfigError(f"cmg settings: {error}") from None


def _ompl_value(planner: str, key: str, text: str) -> Any:
    """A setting's value (a number, true or false) after trying it on the planner over a throwaway SE(2) space."""
    from ompl import base as ob
    from ompl import geometric as og

    value: Any
    if text.lower() in ("true", "false"):
        value = text.lower() == "true"
    else:
        try:
            value = int(text) if re.fullmatch(r"[+-]?\d+", text) else float(text)
        except ValueError:
            raise ConfigError(f"{planner}[{key}={text}]: expected a number, true or false") from None
    si = ob.SpaceInformation(ob.SE2StateSpace())
    instance = getattr(og, planner)(si)
    setter = getattr(instance, setter_name(key), None)
    if setter is None:
        raise ConfigError(f"{planner} has no setting {key!r} (no {setter_name(key)})")
    try:
        setter(value)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{planner}[{key}={text}]: {error}".splitlines()[0]) from None
    return value
