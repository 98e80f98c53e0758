"""The built-in start-pose initialiser ``hull-search``, a built-in plugin
(:mod:`stratapose.tracking.init_search`)."""

from __future__ import annotations

from typing import Any

from stratapose.errors import InputError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import InitialiserRecord

__all__ = ["HullSearch", "stratapose_register_initialisers"]


class HullSearch:
    """People in the visual hull's floor plan, each pose searched with the tracker's cues.

    Settings (``stratapose init --set KEY=VALUE`` or a config's ``[init.hull-search]``): any
    field of :class:`stratapose.tracking.init_search.InitSettings`."""

    def __init__(self, settings: dict[str, Any] | None = None) -> None:
        from stratapose.tracking.init_search import InitSettings

        known = set(InitSettings.__dataclass_fields__)
        unknown = set(settings or {}) - known
        if unknown:
            raise InputError(f"[init.hull-search]: unknown keys {sorted(unknown)}; expected some of {sorted(known)}")
        self.settings = InitSettings(**(settings or {}))

    def find(self, scene, config, *, frame=None, seed=0, backend="auto", device=None, threads=None):
        from stratapose.tracking.init_search import search_start_pose

        return search_start_pose(scene, config, frame=frame, seed=seed, settings=self.settings, backend=backend,
                                 device=device, threads=threads)


@hookimpl
def stratapose_register_initialisers():
    return [InitialiserRecord(name="hull-search", factory=HullSearch,
                              description="people in the visual hull's floor plan, poses by an annealed search")]
