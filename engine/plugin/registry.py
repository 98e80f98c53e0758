"""The plugin registry: built-ins registered explicitly, third parties by entry point.

Modelled on pluggy's ``eggsample`` and conda's plugin manager:

- built-in plugins (:data:`BUILTIN_PLUGINS`) are registered explicitly, by module;
- each entry point of the group ``stratapose`` is loaded in its own ``try``, so a
  broken plugin is reported with its name and skipped (``strict=True`` makes it
  fatal) instead of taking the host down;
- ``check_pending()`` runs for every plugin, so a misspelt hook name is an error
  rather than silence;
- implementations are chosen by name from the config, never by a
  ``firstresult`` race; two records of one kind and one name raise a
  :class:`~stratapose.errors.PluginError` naming both distributions.
"""

from __future__ import annotations

import importlib
import logging
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

import pluggy

from stratapose.errors import PluginError
from stratapose.plugin.hookspecs import PROJECT, StrataposeSpecs
from stratapose.plugin.records import RECORD_TYPES

log = logging.getLogger(__name__)

#: Built-in plugin modules, registered explicitly in this order.
BUILTIN_PLUGINS: list[str] = [
    "stratapose.plugins.cues",
    "stratapose.plugins.coverage",
    "stratapose.plugins.dynamics",
    "stratapose.plugins.body_models",
    "stratapose.plugins.segmenters",
    "stratapose.plugins.initialisers",
]

#: Distribution name reported for built-in plugins.
BUILTIN = "stratapose"

_HOOKS = {
    "cues": "stratapose_register_cues",
    "dynamics": "stratapose_register_dynamics",
    "body_models": "stratapose_register_body_models",
    "segmenters": "stratapose_register_segmenters",
    "initialisers": "stratapose_register_initialisers",
}


@dataclass(frozen=True)
class Registered:
    """A record and where it came from."""

    record: Any
    plugin: str
    distribution: str


@dataclass
class Registry:
    """Every cue, dynamics model, body model and segmenter known to this run.

    Attributes
    ----------
    manager : pluggy.PluginManager
        For the observer hooks (``registry.hook.stratapose_frame_start(...)``).
    kinds : dict
        ``{"cues": {name: Registered}, "dynamics": {...}, "body_models": {...}, "segmenters": {...}}``.
    broken : list of str
        One message per plugin that failed to load and was skipped.
    """

    manager: pluggy.PluginManager
    kinds: dict[str, dict[str, Registered]] = field(default_factory=dict)
    broken: list[str] = field(default_factory=list)
    plugin_dists: dict[str, str] = field(default_factory=dict)

    @property
    def hook(self):
        return self.manager.hook

    def get(self, kind: str, name: str) -> Any:
        """The record of ``kind`` ("cues", "dynamics", "body_models") called ``name``."""
        table = self.kinds.get(kind)
        if table is None:
            raise PluginError(f"unknown plugin kind {kind!r}: expected one of {sorted(_HOOKS)}")
        try:
            return table[name].record
        except KeyError:
            known = ", ".join(sorted(table)) or "none"
            raise PluginError(f"no {kind[:-1] if kind != 'dynamics' else kind} named {name!r}; known: {known}") from None

    def cue(self, name: str):
        return self.get("cues", name)

    def dynamics(self, name: str):
        return self.get("dynamics", name)

    def body_model(self, name: str):
        return self.get("body_models", name)

    def segmenter(self, name: str):
        return self.get("segmenters", name)

    def initialiser(self, name: str):
        return self.get("initialisers", name)

    def origin_of(self, kind: str, name: str) -> str:
        """``"distribution stratapose 0.1.0"`` for the record ``name`` of ``kind``."""
        reg = self.kinds.get(kind, {}).get(name)
        if reg is None:
            return "unknown distribution"
        return f"distribution {reg.distribution} {distribution_version(reg.distribution)}"

    def origin_of_plugin(self, plugin_name: str) -> str:
        """The distribution of a registered plugin (module) by its pluggy name."""
        for table in self.kinds.values():
            for reg in table.values():
                if reg.plugin == plugin_name:
                    return f"distribution {reg.distribution} {distribution_version(reg.distribution)}"
        dist = self.plugin_dists.get(plugin_name, BUILTIN)
        return f"distribution {dist} {distribution_version(dist)}"

    def rows(self) -> list[tuple[str, str, str, str]]:
        """(kind, name, distribution, description) for every record, sorted."""
        out = []
        for kind, table in self.kinds.items():
            for name, reg in sorted(table.items()):
                out.append((kind, name, reg.distribution, getattr(reg.record, "description", "")))
        return out


def _register_checked(pm: pluggy.PluginManager, plugin: Any, name: str) -> None:
    """Register ``plugin`` and validate its hook names; unregister on failure."""
    pm.register(plugin, name=name)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        pm.unregister(name=name)
        raise PluginError(f"plugin {name!r}: {exc}") from exc


def _collect(registry: Registry, pm: pluggy.PluginManager, dists: dict[str, str], strict: bool) -> None:
    for kind, hookname in _HOOKS.items():
        table: dict[str, Registered] = {}
        rtype = RECORD_TYPES[kind]
        for impl in getattr(pm.hook, hookname).get_hookimpls():
            pname = impl.plugin_name
            dist = dists.get(pname, BUILTIN)
            try:
                result = impl.function()
                records = list(result or [])
                for rec in records:
                    if not isinstance(rec, rtype):
                        raise PluginError(
                            f"{hookname} must return {rtype.__name__} records, got {type(rec).__name__}"
                        )
            except Exception as exc:  # a broken plugin must not take the host down
                msg = f"plugin {pname!r} (distribution {dist}) failed in {hookname}: {exc}"
                if strict:
                    raise PluginError(msg) from exc
                registry.broken.append(msg)
                log.error("%s; skipped", msg)
                continue
            for rec in records:
                if rec.name in table:
                    other = table[rec.name]
                    raise PluginError(
                        f"two {kind} named {rec.name!r}: one from distribution {other.distribution} "
                        f"(plugin {other.plugin!r}), one from distribution {dist} (plugin {pname!r})"
                    )
                table[rec.name] = Registered(rec, pname, dist)
        registry.kinds[kind] = table


def load_registry(
    *,
    builtins: list[str] | None = None,
    use_entry_points: bool = True,
    strict: bool = False,
    extra_plugins: list[tuple[str, Any]] | None = None,
) -> Registry:
    """Build the registry.

    Parameters
    ----------
    builtins
        Built-in plugin modules to register (default :data:`BUILTIN_PLUGINS`).
    use_entry_points
        Load third-party plugins from the entry-point group ``stratapose``.
    strict
        Raise :class:`PluginError` on the first broken plugin instead of skipping it.
    extra_plugins
        ``(name, plugin object)`` pairs registered after the built-ins (for tests
        and embedding).
    """
    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(StrataposeSpecs)
    registry = Registry(manager=pm)
    dists: dict[str, str] = {}
    for modname in BUILTIN_PLUGINS if builtins is None else builtins:
        _register_checked(pm, importlib.import_module(modname), modname)
    for name, plugin in extra_plugins or []:
        _register_checked(pm, plugin, name)
        dists[name] = "(embedded)"
    if use_entry_points:
        for ep in entry_points(group=PROJECT):
            dist = ep.dist.name if ep.dist is not None else "unknown distribution"
            label = f"{ep.name} ({dist})"
            name = f"{dist}:{ep.name}"  # unique even when two distributions share an entry-point name
            try:
                plugin = ep.load()
                if pm.is_registered(plugin):
                    continue
                _register_checked(pm, plugin, name)
                dists[name] = dist
            except Exception as exc:
                msg = f"plugin {label} from entry point {ep.value!r} could not be loaded: {type(exc).__name__}: {exc}"
                if strict:
                    raise PluginError(msg) from exc
                registry.broken.append(msg)
                log.error("%s; skipped", msg)
    _collect(registry, pm, dists, strict)
    registry.plugin_dists = dists
    return registry


def distribution_version(dist: str) -> str:
    """The installed version of a distribution (``"unknown"`` when it has no metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    if dist == "(embedded)":
        return "embedded"
    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"
