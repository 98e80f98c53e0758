"""The engine's compute context: which backend a run uses and, for OpenCL, its device,
context and queue (made once per run, shared by the built-in cues and any plugin cue).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from stratapose.errors import InputError, NoDeviceError

log = logging.getLogger(__name__)

__all__ = ["Compute", "make_compute"]


@dataclass(frozen=True)
class Compute:
    """A run's compute context.

    Attributes
    ----------
    backend : str
        ``"opencl"`` or ``"numpy"`` (what ``auto`` resolved to).
    device : str
        The OpenCL device name, or ``"cpu (numpy)"``.
    cl_device, cl_context, cl_queue : pyopencl objects or None
        None on the NumPy backend.
    """

    backend: str
    device: str
    cl_device: object | None = None
    cl_context: object | None = None
    cl_queue: object | None = None


def opencl_compute(device: str | None = None, threads: int | None = None) -> Compute:
    """An OpenCL context and queue on the first device (or the first whose name contains
    ``device``, case-insensitive); :class:`NoDeviceError` when there is none."""
    from stratapose.backends.opencl_env import opencl_initialised, prepare_pocl

    prepare_pocl(threads)
    try:
        import pyopencl as cl
    except ImportError as exc:  # pragma: no cover - pyopencl is a dependency
        raise NoDeviceError(f"pyopencl is not importable: {exc}") from exc
    try:
        devices = [d for p in cl.get_platforms() for d in p.get_devices()]
    except cl.Error as exc:
        raise NoDeviceError(f"no OpenCL platform found ({exc}); install pocl-binary-distribution "
                            "or use --backend numpy") from exc
    if device is not None:
        devices = [d for d in devices if device.lower() in d.name.lower()]
    if not devices:
        want = f" matching {device!r}" if device else ""
        raise NoDeviceError(f"no OpenCL device{want} found; use --backend numpy")
    dev = devices[0]
    ctx = cl.Context([dev])
    opencl_initialised()
    return Compute("opencl", dev.name.strip(), dev, ctx, cl.CommandQueue(ctx))


def make_compute(name: str = "auto", device: str | None = None, threads: int | None = None) -> Compute:
    """``auto`` takes OpenCL when a device exists, else NumPy with a warning; an explicit
    ``opencl`` without a device is a :class:`NoDeviceError`."""
    if name not in ("auto", "opencl", "numpy"):
        raise InputError(f"--backend: expected auto, opencl or numpy, got {name!r}")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise InputError(f"--threads must be an integer >= 1, got {threads!r}")
    if name == "numpy":
        return Compute("numpy", "cpu (numpy)")
    try:
        return opencl_compute(device, threads)
    except NoDeviceError as exc:
        if name == "opencl":
            raise
        log.warning("no OpenCL device (%s); using the NumPy backend", exc)
        return Compute("numpy", "cpu (numpy)")
