"""The hooks of stratapose's plugin system (pluggy project name ``stratapose``).

A plugin is a module or object with functions marked ``@hookimpl``. Third-party
plugins are found through the entry-point group ``stratapose``::

    # pyproject.toml of the plugin's own package
    [project.entry-points.stratapose]
    my_cue = "my_cue_plugin"

Registration hooks return typed, self-validating records (see
:mod:`stratapose.plugin.records`) whose ``name`` is how a config chooses them; two
records of one kind and one name are a :class:`~stratapose.errors.PluginError`
naming both distributions. Observer hooks are called once per frame, never
per particle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from stratapose.plugin.records import BodyModelRecord, CueRecord, DynamicsRecord

__all__ = ["PROJECT", "hookspec", "hookimpl", "StrataposeSpecs"]

PROJECT = "stratapose"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class StrataposeSpecs:
    """Hook specifications. Every hook is optional for a plugin."""

    @hookspec
    def stratapose_register_cues(self) -> Iterable["CueRecord"]:
        """Return the cues this plugin provides.

        Example::

            from stratapose.plugin.hookspecs import hookimpl
            from stratapose.plugin.records import CueRecord

            @hookimpl
            def stratapose_register_cues():
                return [CueRecord(name="my-cue", factory=MyCue, per_camera=False,
                                  description="fraction of points on red pixels")]
        """

    @hookspec
    def stratapose_register_dynamics(self) -> Iterable["DynamicsRecord"]:
        """Return the dynamics models this plugin provides.

        Example::

            @hookimpl
            def stratapose_register_dynamics():
                return [DynamicsRecord(name="still", factory=StillDynamics)]
        """

    @hookspec
    def stratapose_register_body_models(self) -> Iterable["BodyModelRecord"]:
        """Return the body models this plugin provides.

        Example::

            @hookimpl
            def stratapose_register_body_models():
                return [BodyModelRecord(name="thin-22", factory=ThinBodyModel)]
        """

    @hookspec
    def stratapose_frame_start(self, frame: int, data: Any) -> None:
        """Called once per frame before any layer is evaluated.

        Example::

            @hookimpl
            def stratapose_frame_start(frame, data):
                print("tracking frame", frame)
        """

    @hookspec
    def stratapose_frame_end(self, frame: int, estimates: dict[str, Any]) -> None:
        """Called once per frame with the frame's estimates (person id -> estimate).

        Example::

            @hookimpl
            def stratapose_frame_end(frame, estimates):
                for pid, est in estimates.items():
                    print(frame, pid, est["params"][:3])
        """
