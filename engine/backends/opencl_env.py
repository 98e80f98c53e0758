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


# --------------------------------------------------------------------------------------
# fork safety
# --------------------------------------------------------------------------------------
#: pid of the process that initialised OpenCL, or None.
_OPENCL_PID: int | None = None
#: True in a child forked after its parent initialised OpenCL.
_FORKED_AFTER_OPENCL = False


def opencl_initialised() -> None:
    """Record that this process has initialised OpenCL (called by the OpenCL backend)."""
    global _OPENCL_PID
    _OPENCL_PID = os.getpid()


def _after_fork_in_child() -> None:
    global _FORKED_AFTER_OPENCL
    if _OPENCL_PID is not None and _OPENCL_PID != os.getpid():
        _FORKED_AFTER_OPENCL = True


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def check_not_forked(backend: str = "auto") -> None:
    """Refuse to track in a child forked after OpenCL was initialised in its parent: the
    OpenCL runtime's threads and device state do not survive a fork (the child hangs or
    crashes). Worker processes must be *spawned* (``multiprocessing.get_context("spawn")``).

    Raises
    ------
    StrataposeError
        In such a child, unless ``backend == "numpy"``.
    """
    from stratapose.errors import StrataposeError

    if _FORKED_AFTER_OPENCL and backend != "numpy":
        raise StrataposeError(
            f"this process (pid {os.getpid()}) was forked after OpenCL was initialised in its parent "
            f"(pid {_OPENCL_PID}); OpenCL does not survive a fork. Start worker processes with "
            "multiprocessing.get_context('spawn') (or concurrent.futures.ProcessPoolExecutor(mp_context=...)), "
            "or track with backend='numpy' in the child")
