"""stratapose: markerless multi-person motion capture from calibrated studio cameras.

The library API (docs/api.md)::

    import stratapose
    for result in stratapose.track("takes/bump", seed=0):
        ...

Names are imported on first use, so ``import stratapose`` stays light.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from stratapose.plugin.api import PLUGIN_API

try:
    __version__ = version("stratapose")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

_LAZY = {
    "track": "stratapose.api",
    "Tracker": "stratapose.api",
    "load_scene": "stratapose.api",
    "load_config": "stratapose.api",
    "FrameResult": "stratapose.api",
    "PersonPose": "stratapose.api",
    "Checkpoint": "stratapose.api",
    "MemorySource": "stratapose.scene.memory",
    "FrameSource": "stratapose.scene.memory",
    "BodyLayout": "stratapose.body.layout",
    "synthesise": "stratapose.synth.take",
}

__all__ = ["__version__", "PLUGIN_API", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'stratapose' has no attribute {name!r}")
