"""Typed, self-validating records returned by the registration hooks."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

from stratapose.errors import PluginError

__all__ = ["CueRecord", "DynamicsRecord", "BodyModelRecord", "RECORD_TYPES"]

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


def _check(kind: str, name: Any, factory: Any, description: Any) -> None:
    if not isinstance(name, str) or not _NAME.match(name):
        raise PluginError(
            f"{kind} record: name must be a lower-case string matching {_NAME.pattern}, got {name!r}"
        )
    if not callable(factory):
        raise PluginError(f"{kind} record {name!r}: factory must be callable, got {type(factory).__name__}")
    if not isinstance(description, str):
        raise PluginError(f"{kind} record {name!r}: description must be a string")


@dataclass(frozen=True)
class CueRecord:
    """A cue.

    Attributes
    ----------
    name : str
        How a config names it (``cues = ["overlap", "my-cue"]``).
    factory : callable
        ``factory(context, settings) -> cue`` once per run; the cue object follows
        the protocol documented in ``docs/plugins.md``.
    per_camera : bool
        True when the cue returns ``sums`` and ``counts`` shaped
        (people, particles, parts, cameras); False for (people, particles, parts).
    description : str
        One line for ``stratapose plugins``.
    """

    name: str
    factory: Callable[..., Any]
    per_camera: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        _check("cue", self.name, self.factory, self.description)
        if not isinstance(self.per_camera, bool):
            raise PluginError(f"cue record {self.name!r}: per_camera must be a bool")


@dataclass(frozen=True)
class DynamicsRecord:
    """A dynamics model: ``factory(settings) -> dynamics``."""

    name: str
    factory: Callable[..., Any]
    description: str = ""

    def __post_init__(self) -> None:
        _check("dynamics", self.name, self.factory, self.description)


@dataclass(frozen=True)
class BodyModelRecord:
    """A body model keeping the conventions' parts, joints and 22 parameters:
    ``factory(person) -> body model``."""

    name: str
    factory: Callable[..., Any]
    description: str = ""

    def __post_init__(self) -> None:
        _check("body model", self.name, self.factory, self.description)


RECORD_TYPES = {"cues": CueRecord, "dynamics": DynamicsRecord, "body_models": BodyModelRecord}
