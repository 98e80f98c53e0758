"""OpenCL environment set-up that must happen before the first platform query.

PoCL reads ``POCL_CACHE_DIR`` (where compiled kernels are kept) and
``POCL_MAX_PTHREAD_COUNT`` (worker threads) when the platform is first
queried, so :func:`prepare_pocl` must run before ``pyopencl`` lists platforms.
"""

from __future__ import annotations

import os
from pathlib import Path


def user_cache_dir() -> Path:
    """The per-user cache folder of stratapose (``$XDG_CACHE_HOME/stratapose``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "stratapose"


def prepare_pocl(threads: int | None = None) -> Path:
    """Point PoCL's kernel cache at the user's cache and set its thread count.

    Parameters
    ----------
    threads
        Worker threads for PoCL (``POCL_MAX_PTHREAD_COUNT``); None keeps PoCL's default.

    Returns
    -------
    Path
        The kernel cache folder in force (an existing ``POCL_CACHE_DIR`` is respected).
    """
    if "POCL_CACHE_DIR" not in os.environ:
        path = user_cache_dir() / "pocl"
        path.mkdir(parents=True, exist_ok=True)
        os.environ["POCL_CACHE_DIR"] = str(path)
    if threads is not None:
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        os.environ["POCL_MAX_PTHREAD_COUNT"] = str(int(threads))
    return Path(os.environ["POCL_CACHE_DIR"])
