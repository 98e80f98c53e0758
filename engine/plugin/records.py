"""Typed, self-validating records returned by the registration hooks."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

from stratapose.errors import PluginError
from stratapose.plugin.api import PLUGIN_API

__all__ = ["CueRecord", "DynamicsRecord", "BodyModelRecord", "SegmenterRecord", "InitialiserRecord", "RECORD_TYPES"]

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


def _check_api(kind: str, name: str, api: Any) -> None:
    if not isinstance(api, int) or isinstance(api, bool) or api < 1:
        raise PluginError(f"{kind} record {name!r}: api must be an integer >= 1, got {api!r}")
    if api > PLUGIN_API:
        raise PluginError(f"{kind} record {name!r} was written for plugin API {api}; this stratapose has plugin "
                          f"API {PLUGIN_API}: upgrade stratapose or use an older release of the plugin")


class _Checked:
    """The checks every record makes when it is built (name, factory, description, api)."""

    KIND = "record"

    def __post_init__(self) -> None:
        _check(self.KIND, self.name, self.factory, self.description)
        _check_api(self.KIND, self.name, self.api)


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
class CueRecord(_Checked):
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
    api : int
        The plugin API the record was written for (``stratapose.PLUGIN_API``); a record for a
        newer API than this stratapose's is refused.
    """

    name: str
    factory: Callable[..., Any]
    per_camera: bool = False
    description: str = ""
    api: int = PLUGIN_API

    KIND = "cue"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.per_camera, bool):
            raise PluginError(f"cue record {self.name!r}: per_camera must be a bool")


@dataclass(frozen=True)
class DynamicsRecord(_Checked):
    """A dynamics model.

    Attributes
    ----------
    name : str
        How a config names it (``tracker.dynamics``).
    factory : callable
        ``factory(settings: dict, context: DynamicsContext) -> Dynamics`` once per run
        (:class:`stratapose.plugin.protocols.Dynamics`); ``settings`` is ``[dynamics.<name>]``.
    description : str
    api : int
        The plugin API the record was written for.
    """

    name: str
    factory: Callable[..., Any]
    description: str = ""
    api: int = PLUGIN_API
    KIND = "dynamics"


@dataclass(frozen=True)
class BodyModelRecord(_Checked):
    """A body model.

    Attributes
    ----------
    name : str
        How a config names it (``tracker.body_model``).
    factory : callable
        ``factory(person: Person, settings: dict) -> BodyModel`` once per person
        (:class:`stratapose.plugin.protocols.BodyModel`); ``settings`` is
        ``[body_model.<name>]``. The model owns the layout (parameters, parts, layers,
        segments, shapes) and outputs at least the conventions' 15 joints.
    description : str
    api : int
        The plugin API the record was written for.
    """

    name: str
    factory: Callable[..., Any]
    description: str = ""
    api: int = PLUGIN_API
    KIND = "body model"


@dataclass(frozen=True)
class SegmenterRecord(_Checked):
    """A segmenter (plugin API 2).

    Attributes
    ----------
    name : str
        How a scene names it (``[segmentation] method = "<name>"``); the built-ins are
        ``chroma``, ``background`` and ``median`` (``masks`` is reserved).
    factory : callable
        ``factory(context: SegmenterContext, settings: dict) -> Segmenter`` once per run
        (:class:`stratapose.plugin.protocols.Segmenter`); ``settings`` is
        ``[segmentation.<name>]`` of ``scene.toml``.
    description : str
    api : int
        The plugin API the record was written for (at least 2: segmenters are new in 2).
    """

    name: str
    factory: Callable[..., Any]
    description: str = ""
    api: int = PLUGIN_API
    KIND = "segmenter"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.name == "masks":
            raise PluginError("segmenter record 'masks': the name is reserved (masks read from files)")


@dataclass(frozen=True)
class InitialiserRecord(_Checked):
    """A start-pose initialiser (plugin API 2).

    Attributes
    ----------
    name : str
        How ``stratapose init --method <name>`` chooses it (built-in: ``hull-search``).
    factory : callable
        ``factory(settings: dict) -> Initialiser`` (:class:`stratapose.plugin.protocols.Initialiser`).
    description : str
    api : int
        The plugin API the record was written for (at least 2: initialisers are new in 2).
    """

    name: str
    factory: Callable[..., Any]
    description: str = ""
    api: int = PLUGIN_API
    KIND = "initialiser"


RECORD_TYPES = {"cues": CueRecord, "dynamics": DynamicsRecord, "body_models": BodyModelRecord,
                "segmenters": SegmenterRecord, "initialisers": InitialiserRecord}
