"""Backend selection: :func:`make_backend` picks the OpenCL backend or the NumPy reference.

Above :mod:`stratapose.backends.base` and both backends (which import the base), so that
no backend module imports this one.
"""

from __future__ import annotations

import logging

from stratapose.backends.base import CueBackend
from stratapose.backends.settings import CueSettings
from stratapose.errors import InputError, NoDeviceError

log = logging.getLogger(__name__)

__all__ = ["make_backend", "backend_for"]


def backend_for(compute, settings: CueSettings | None = None, local_size: int = 32) -> CueBackend:
    """The cue backend on a run's :class:`~stratapose.backends.compute.Compute`."""
    if compute.backend == "numpy":
        from stratapose.backends.reference.backend import NumpyBackend

        return NumpyBackend(settings)
    from stratapose.backends.opencl import OpenCLBackend

    return OpenCLBackend(settings, local_size=local_size, compute=compute)


def make_backend(name: str = "auto", settings: CueSettings | None = None, device: str | None = None,
                 threads: int | None = None, local_size: int = 32) -> CueBackend:
    """Select a backend: ``auto`` takes OpenCL when a device exists, else NumPy with a warning;
    an explicit ``opencl`` without a device is a :class:`NoDeviceError`.
    A device whose kernels fail to build is always a :class:`BackendError`, never a fallback."""
    if name not in ("auto", "opencl", "numpy"):
        raise InputError(f"--backend: expected auto, opencl or numpy, got {name!r}")
    if name == "numpy":
        from stratapose.backends.reference.backend import NumpyBackend

        return NumpyBackend(settings)
    try:
        from stratapose.backends.opencl import OpenCLBackend

        return OpenCLBackend(settings, device=device, threads=threads, local_size=local_size)
    except NoDeviceError as exc:
        if name == "opencl":
            raise
        log.warning("no OpenCL device (%s); using the NumPy backend", exc)
        from stratapose.backends.reference.backend import NumpyBackend

        return NumpyBackend(settings)
