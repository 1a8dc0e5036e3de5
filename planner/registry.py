"""Planners by name: ``make_planner("pdm", horizon_s=3.0)``.

The rule-based planners are imported when first made; ``learned`` imports ``planner.learned``
(and with it torch and the model) only when asked for.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from planner.plan import Planner


def _expert(**options) -> Planner:
    from planner.rules.expert import ExpertPlanner

    return _construct("expert", ExpertPlanner, options)


def _constant_velocity(**options) -> Planner:
    from planner.rules.constant_velocity import ConstantVelocityPlanner

    return _construct("constant-velocity", ConstantVelocityPlanner, options)


def _idm(**options) -> Planner:
    from planner.rules.idm import IDMPlanner

    return _construct("idm", IDMPlanner, options)


def _pdm(**options) -> Planner:
    from planner.rules.pdm import PDMPlanner

    return _construct("pdm", PDMPlanner, options)


def _learned(**options) -> Planner:
    if "checkpoint" not in options:
        raise ValueError("planner 'learned' needs the option checkpoint=<path of a trained checkpoint>")
    try:
        from planner import learned
    except ModuleNotFoundError as exc:
        if exc.name != "planner.learned":
            raise
        raise ValueError("planner 'learned' is not available: the module planner.learned is missing") from exc
    return _construct("learned", learned.LearnedPlanner, options)


PLANNERS: dict[str, Callable[..., Planner]] = {
    "expert": _expert,
    "constant-velocity": _constant_velocity,
    "idm": _idm,
    "pdm": _pdm,
    "learned": _learned,
}


def _construct(name: str, cls: type, options: dict) -> Planner:
    """``cls(**options)``, with a ValueError naming the planner when an option is unknown."""
    try:
        inspect.signature(cls).bind(**options)
    except TypeError as exc:
        raise ValueError(f"planner {name!r}: {exc}") from exc
    return cls(**options)


def make_planner(name: str, **options) -> Planner:
    """A new planner of the given name, configured by keyword options of its class."""
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known planners: {', '.join(PLANNERS)}") from None
    return factory(**options)
