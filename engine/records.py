"""Deprecated import path: use :mod:`stratapose.plugin.records` (kept for one release, removed in 0.3)."""

from __future__ import annotations

import warnings

from stratapose.plugin.records import *  # noqa: F401,F403
from stratapose.plugin.records import __all__  # noqa: F401

warnings.warn("stratapose.records is deprecated: import from stratapose.plugin.records", DeprecationWarning, stacklevel=2)
