"""The hooks of stratapose's plugin system (pluggy project name ``stratapose``).

A plugin is a module or object with functions marked ``@hookimpl``. Third-party plugins are
found through the entry-point group ``stratapose``::

    # pyproject.toml of the plugin's own package
    [project.entry-points.stratapose]
    my_cue = "my_cue_plugin"

Registration hooks return typed, self-validating records (:mod:`stratapose.plugin.records`)
whose ``name`` is how a config chooses them; two records of one kind and one name are a
:class:`~stratapose.errors.PluginError` naming both distributions. What the records'
factories return follows the protocols of :mod:`stratapose.plugin.protocols`. Observer
hooks are called once per frame, never per particle, with read-only copies.

Compatibility (docs/plugins.md): this module is part of plugin API
:data:`stratapose.PLUGIN_API`. A hook that is to go away is first marked with pluggy's
``warn_on_impl`` (implementations then get a ``DeprecationWarning`` at registration) for at
least one minor release before the API number is raised.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from stratapose.plugin.context import FrameData
    from stratapose.plugin.records import (BodyModelRecord, CueRecord, DynamicsRecord, InitialiserRecord,
                                           SegmenterRecord)

__all__ = ["PROJECT", "hookspec", "hookimpl", "StrataposeSpecs"]

PROJECT = "stratapose"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class StrataposeSpecs:
    """Hook specifications. Every hook is optional for a plugin."""

    @hookspec
    def stratapose_register_cues(self) -> list[CueRecord]:
        """Return the cues this plugin provides (called once, when the registry is built).

        Example::

            from stratapose.plugin.hookspecs import hookimpl
            from stratapose.plugin.records import CueRecord

            @hookimpl
            def stratapose_register_cues():
                return [CueRecord(name="my-cue", factory=MyCue, per_camera=False,
                                  description="fraction of points on red pixels")]
        """

    @hookspec
    def stratapose_register_dynamics(self) -> list[DynamicsRecord]:
        """Return the dynamics models this plugin provides (called once).

        Example::

            @hookimpl
            def stratapose_register_dynamics():
                return [DynamicsRecord(name="still", factory=StillDynamics)]
        """

    @hookspec
    def stratapose_register_body_models(self) -> list[BodyModelRecord]:
        """Return the body models this plugin provides (called once).

        Example::

            @hookimpl
            def stratapose_register_body_models():
                return [BodyModelRecord(name="thin-22", factory=ThinBodyModel)]
        """

    @hookspec
    def stratapose_register_segmenters(self) -> list[SegmenterRecord]:
        """Return the segmenters this plugin provides (called once; plugin API 2).

        Example::

            @hookimpl
            def stratapose_register_segmenters():
                return [SegmenterRecord(name="depth-key", factory=DepthKeyer,
                                        description="foreground nearer than 4 m")]
        """

    @hookspec
    def stratapose_register_initialisers(self) -> list[InitialiserRecord]:
        """Return the start-pose initialisers this plugin provides (called once; plugin API 2).

        Example::

            @hookimpl
            def stratapose_register_initialisers():
                return [InitialiserRecord(name="keypoints", factory=KeypointInitialiser,
                                          description="triangulated 2D keypoints of a detector")]
        """

    @hookspec
    def stratapose_frame_start(self, frame: int, data: FrameData) -> None:
        """Called once per frame before any layer is evaluated.

        :param frame: The scene frame number about to be tracked.
        :param data: The frame's images, silhouettes and maps (read-only copies).

        Example::

            @hookimpl
            def stratapose_frame_start(frame, data):
                print("tracking frame", frame, "with", len(data.images), "cameras")
        """

    @hookspec
    def stratapose_frame_end(self, frame: int, estimates: dict[str, dict[str, np.ndarray | list[str]]]) -> None:
        """Called once per frame with the frame's estimates.

        :param frame: The scene frame number just tracked.
        :param estimates: Person id -> ``{"params": (P,), "joints": (J, 3), "confidence":
            (parts,), "lost": [part, ...]}``, or ``{"absent": True}`` for a person reported
            absent in this frame; read-only copies (writing raises ValueError, reported as a
            PluginError naming the plugin).

        Example::

            @hookimpl
            def stratapose_frame_end(frame, estimates):
                for pid, est in estimates.items():
                    print(frame, pid, est["joints"][0])
        """
