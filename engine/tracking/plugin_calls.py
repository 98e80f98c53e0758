"""Every call from the tracker into a plugin, wrapped: a failure is a ``PluginError`` naming
the plugin, its distribution and the hook or method; outputs are checked before use."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from stratapose.errors import PluginError, StrataposeError
from stratapose.plugin.registry import Registry

__all__ = ["PluginCalls", "read_only"]


def read_only(value: Any) -> Any:
    """A deep copy of ``value`` whose arrays cannot be written (for observers)."""
    if isinstance(value, np.ndarray):
        out = np.array(value, copy=True)
        out.setflags(write=False)
        return out
    if isinstance(value, Mapping):
        return {k: read_only(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(read_only(v) for v in value)
    return value


class PluginCalls:
    """Calls into the plugins of one run."""

    def __init__(self, registry: Registry) -> None:
        self.registry = registry

    def origin(self, kind: str, name: str) -> str:
        """``"cue 'edge' (distribution stratapose 0.2.0)"``."""
        label = {"cues": "cue", "dynamics": "dynamics model", "body_models": "body model", "segmenters": "segmenter",
                 "initialisers": "initialiser"}.get(kind, kind)
        return f"{label} {name!r} ({self.registry.origin_of(kind, name)})"

    def call(self, kind: str, name: str, what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)``; an exception that is not one of ours becomes a
        :class:`PluginError` naming the plugin and ``what`` (the hook or method)."""
        try:
            return fn(*args, **kwargs)
        except StrataposeError:
            raise
        except Exception as exc:
            raise PluginError(f"{self.origin(kind, name)}: {what} failed: {type(exc).__name__}: {exc}") from exc

    def check_array(self, kind: str, name: str, what: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
        """``value`` as a finite float64 array of ``shape``, or a PluginError naming the plugin."""
        if not isinstance(value, np.ndarray):
            raise PluginError(f"{self.origin(kind, name)}: {what} must return an array {shape}, "
                              f"got {type(value).__name__}")
        if value.shape != shape:
            raise PluginError(f"{self.origin(kind, name)}: {what} returned shape {value.shape}, expected {shape}")
        if not np.issubdtype(value.dtype, np.floating):
            raise PluginError(f"{self.origin(kind, name)}: {what} returned dtype {value.dtype}, expected float")
        if not np.all(np.isfinite(value)):
            raise PluginError(f"{self.origin(kind, name)}: {what} returned non-finite values")
        return value if value.dtype == np.float64 else value.astype(np.float64)

    def observe(self, hook: str, **kwargs: Any) -> None:
        """Call every implementation of an observer hook in turn, with read-only arguments;
        a failure names the plugin and its distribution."""
        caller = getattr(self.registry.hook, hook)
        impls = caller.get_hookimpls()
        if not impls:
            return
        frozen = {k: read_only(v) for k, v in kwargs.items()}
        for impl in reversed(impls):  # pluggy's own order: last registered first
            try:
                impl.function(**{k: frozen[k] for k in impl.argnames})
            except StrataposeError:
                raise
            except Exception as exc:
                raise PluginError(f"plugin {impl.plugin_name!r} ({self.registry.origin_of_plugin(impl.plugin_name)}): "
                                  f"{hook} failed: {type(exc).__name__}: {exc}") from exc
