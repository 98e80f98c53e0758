"""Deprecated import path: use :mod:`stratapose.plugin.hookspecs` (kept for one release, removed in 0.3)."""

from __future__ import annotations

import warnings

from stratapose.plugin.hookspecs import *  # noqa: F401,F403
from stratapose.plugin.hookspecs import __all__  # noqa: F401

warnings.warn("stratapose.hookspecs is deprecated: import from stratapose.plugin.hookspecs", DeprecationWarning, stacklevel=2)
