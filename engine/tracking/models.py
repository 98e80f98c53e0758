"""The run's body models, betas and dynamics state layout, built from the registry and checked
against the protocols (a wrong one is a PluginError naming the plugin)."""

from __future__ import annotations

from typing import Any

import numpy as np

from stratapose.body.layout import BodyLayout
from stratapose.errors import InputError, PluginError
from stratapose.plugin.protocols import BodyModel
from stratapose.tracking.plugin_calls import PluginCalls

__all__ = ["make_bodies", "part_betas", "state_layout", "CONVENTION_PARTS"]

#: The conventions' part names: a [beta] key among them is never an error (it may belong to
#: another body model than the one in use).
CONVENTION_PARTS = ("torso", "l_arm", "r_arm", "l_leg", "r_leg")
_MEMBERS = ("name", "layout", "person", "joints", "params_from_joints", "constrain", "segment_frames", "transforms",
            "segment_frames_from_joints", "shapes", "surface", "rings")


def make_bodies(calls: PluginCalls, registry: Any, cfg: dict[str, Any], name: str, persons: list) -> list:
    """Each person's body model from the record ``name`` (a frame source may give a body
    model instead of a Person), checked against the protocol; all share one layout."""
    rec = registry.body_model(name)
    settings = dict(cfg.get("body_model", {}).get(name, {}))
    bodies = []
    for person in persons:
        if isinstance(person, BodyModel):
            bodies.append(person)
            continue
        body = calls.call("body_models", name, "its factory", rec.factory, person, settings)
        if not isinstance(body, BodyModel):
            missing = [m for m in _MEMBERS if not hasattr(body, m)]
            raise PluginError(f"{calls.origin('body_models', name)}: its factory returned a "
                              f"{type(body).__name__!r}, which lacks {missing} (see the BodyModel protocol)")
        if not isinstance(body.layout, BodyLayout):
            raise PluginError(f"{calls.origin('body_models', name)}: layout must be a BodyLayout, got "
                              f"{type(body.layout).__name__}")
        bodies.append(body)
    if not bodies:
        raise InputError("the scene has no people to track")
    if any(b.layout != bodies[0].layout for b in bodies):
        raise PluginError(f"{calls.origin('body_models', name)}: every person of a run needs the same layout")
    return bodies


def part_betas(cfg: dict[str, Any], layout: BodyLayout) -> np.ndarray:
    """beta (parts,) per part of the layout: ``[beta] <part>``, else ``[beta] default``."""
    table = cfg["beta"]
    parts = layout.parts
    unknown = sorted(set(table) - set(parts) - {"default"} - set(CONVENTION_PARTS))
    if unknown:
        raise InputError(f"config [beta]: unknown parts {unknown} for body model {layout.name!r}; "
                         f"expected some of {list(parts)} or 'default'")
    return np.array([float(table.get(p, table.get("default", 2.0))) for p in parts])


def state_layout(calls: PluginCalls, name: str, dynamics: Any,
                 layout: BodyLayout) -> tuple[dict[str, int], dict[str, tuple[int, ...]]]:
    """``(key -> owning part index, key -> per-particle shape)`` from the dynamics model's
    ``state_spec``, checked."""
    spec = calls.call("dynamics", name, "state_spec", dynamics.state_spec)
    parts: dict[str, int] = {}
    shapes: dict[str, tuple[int, ...]] = {}
    for item in list(spec or []):
        key, part, shape = getattr(item, "name", None), getattr(item, "part", None), getattr(item, "shape", None)
        if not isinstance(key, str) or key in parts:
            raise PluginError(f"{calls.origin('dynamics', name)}: state_spec: names must be distinct strings, "
                              f"got {key!r}")
        if part not in layout.parts:
            raise PluginError(f"{calls.origin('dynamics', name)}: state {key!r}: part {part!r} is not one of "
                              f"{list(layout.parts)}")
        try:
            shape = tuple(int(x) for x in shape)
        except TypeError:
            raise PluginError(f"{calls.origin('dynamics', name)}: state {key!r}: shape must be a tuple of ints, "
                              f"got {shape!r}") from None
        parts[key] = layout.parts.index(part)
        shapes[key] = shape
    return parts, shapes
