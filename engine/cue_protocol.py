"""Deprecated import path: use :mod:`stratapose.plugin.context` (kept for one release, removed in 0.3)."""

from __future__ import annotations

import warnings

from stratapose.plugin.context import *  # noqa: F401,F403
from stratapose.plugin.context import __all__  # noqa: F401

warnings.warn("stratapose.cue_protocol is deprecated: import from stratapose.plugin.context", DeprecationWarning, stacklevel=2)
