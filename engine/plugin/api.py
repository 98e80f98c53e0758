"""The plugin API version (see docs/plugins.md, Compatibility).

:data:`PLUGIN_API` is an integer, raised by one whenever something a plugin may rely on
changes incompatibly or a plugin kind is added. Records say which API they were written for
(``api=``, default the current one); a record for a newer API than this stratapose's is
refused with a message naming it.
"""

from __future__ import annotations

__all__ = ["PLUGIN_API"]

#: 1: the first versioned API (stratapose 0.2): typed records with ``api``, the BodyModel,
#: Dynamics and Cue protocols of :mod:`stratapose.plugin.protocols`, the contexts of
#: :mod:`stratapose.plugin.context`.
#: 2: two new plugin kinds, segmenters (``stratapose_register_segmenters``, ``SegmenterRecord``,
#: the ``Segmenter`` protocol, ``SegmenterContext``) and start-pose initialisers
#: (``stratapose_register_initialisers``, ``InitialiserRecord``, the ``Initialiser`` protocol);
#: the kinds of API 1 are unchanged, so records written for API 1 still load.
PLUGIN_API = 2
