"""Public helpers for OpenCL cue plugins: the plugin header, program building, device frames.

A plugin cue that runs its own kernels on the engine's context and queue (``CueContext.cl_context``,
``cl_queue``) uses three things from here:

- the header ``stratapose_plugin.h`` (package data of ``stratapose.kernels``, text from
  :func:`header_source`): the camera layout accessors, the engine's distorted projection and
  the silhouette bit lookup, as scalar OpenCL C functions (one point per call);
- :func:`build_program`: builds a plugin's source with that header inlined and the engine's
  build options, once per context, source and options;
- :class:`DeviceFrame`: device buffers of the cameras (once per run) and of the frame's
  bit-packed silhouettes (updated once per frame with :meth:`DeviceFrame.update`).

The header's arithmetic is the engine's, operation for operation (no fma contraction,
correctly rounded division), so its pixels are those of the built-in cues. :func:`project` and
:func:`silhouette_bit` are its NumPy twins for a plugin's NumPy fallback: the same float32
values, bit for bit. Layouts are in the header's top comment and in :class:`DeviceFrame`.
"""

from __future__ import annotations

import re
import threading
import weakref
from collections.abc import Sequence
from importlib import resources
from typing import TYPE_CHECKING, Any

import numpy as np

from stratapose.backends.checks import check_array
from stratapose.backends.opencl import BUILD_OPTIONS as _ENGINE_BUILD_OPTIONS
from stratapose.backends.packing.inputs import CAM_STRIDE, CAMI_STRIDE, CameraPack, pack_rig
from stratapose.backends.reference import ops
from stratapose.errors import BackendError, InputError

from stratapose.backends.packing.frame import pack_bits

if TYPE_CHECKING:  # pragma: no cover
    from stratapose.backends.packing.frame import FrameInputs
    from stratapose.cameras.rig import CameraRig

__all__ = ["HEADER", "PLUGIN_OPENCL_API", "BUILD_OPTIONS", "header_source", "plugin_source", "build_program",
           "DeviceFrame", "pack_rig", "project", "project_raw", "silhouette_bit"]

#: File name of the public header, as a plugin includes it: ``#include "stratapose_plugin.h"``.
HEADER = "stratapose_plugin.h"
#: Version of the header and of this module (``SP_PLUGIN_API`` in the header).
PLUGIN_OPENCL_API = 1
#: The engine's build options (``stratapose.backends.opencl.BUILD_OPTIONS``); every plugin program
#: is built with them, before its own.
BUILD_OPTIONS: tuple[str, ...] = tuple(_ENGINE_BUILD_OPTIONS)
#: Options that would change the header's float results (fma contraction, relaxed math).
FORBIDDEN_OPTIONS = ("-cl-mad-enable", "-cl-fast-relaxed-math", "-cl-unsafe-math-optimizations",
                     "-cl-finite-math-only", "-cl-no-signed-zeros", "-cl-denorms-are-zero")

_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*[<"]' + re.escape(HEADER) + r'[>"][^\n]*$', re.MULTILINE)
_lock = threading.Lock()
#: context -> {(source, options): program}; entries go with their context.
_programs: weakref.WeakKeyDictionary[Any, dict[tuple[str, tuple[str, ...]], Any]] = weakref.WeakKeyDictionary()


def header_source() -> str:
    """Text of ``stratapose_plugin.h`` (the installed package data)."""
    return (resources.files("stratapose.kernels") / HEADER).read_text()


def plugin_source(source: str) -> str:
    """``source`` with the header inlined, as :func:`build_program` compiles it.

    The header replaces the line ``#include "stratapose_plugin.h"`` (the first one; further ones
    are dropped), or goes before the source when it has none; ``#line`` directives keep the
    compiler's line numbers those of ``source``. Inlining (rather than an include path) keeps
    PoCL's kernel cache key covering the header.
    """
    header = header_source().rstrip("\n") + "\n"
    matches = list(_INCLUDE.finditer(source))
    if not matches:
        return header + "#line 1\n" + source
    out, pos = [], 0
    for k, m in enumerate(matches):
        line = source.count("\n", 0, m.start()) + 1  # the include's line number in source
        out.append(source[pos:m.start()])
        out.append((header if k == 0 else "") + f"#line {line + 1}")
        pos = m.end()
    out.append(source[pos:])
    return "".join(out)


def _check_options(options: Sequence[str]) -> tuple[str, ...]:
    if isinstance(options, str):
        raise InputError(f"build_program: options must be a sequence of strings, got the string {options!r}")
    opts = tuple(options)
    for o in opts:
        if not isinstance(o, str):
            raise InputError(f"build_program: options must be strings, got {o!r}")
        if o.strip() in FORBIDDEN_OPTIONS:
            raise InputError(f"build_program: option {o!r} changes float results; the header's projection "
                             "agrees with the engine's only without it")
    return opts


def build_program(cl_context: Any, source: str, options: Sequence[str] = ()) -> Any:
    """Build a plugin's OpenCL source for ``cl_context`` with the header and the engine's options.

    Parameters
    ----------
    cl_context : pyopencl.Context
        The engine's context (``CueContext.cl_context``).
    source : str
        OpenCL C 1.2 source; ``#include "stratapose_plugin.h"`` to use the header (see
        :func:`plugin_source`).
    options : sequence of str
        Build options after :data:`BUILD_OPTIONS` (e.g. ``("-DLOCAL=32",)``); the relaxed-math
        options of :data:`FORBIDDEN_OPTIONS` are refused.

    Returns
    -------
    pyopencl.Program
        Built once per context, source and options, then taken from a cache (safe from several
        threads); the cache entry goes when the context does.

    Raises
    ------
    InputError
        For a forbidden or non-string option.
    BackendError
        When the build fails, with the compiler's log.
    """
    import pyopencl as cl

    opts = _check_options(options)
    key = (source, opts)
    with _lock:
        per_ctx = _programs.setdefault(cl_context, {})
        prog = per_ctx.get(key)
        if prog is None:
            all_opts = [*BUILD_OPTIONS, *opts]
            try:
                prog = cl.Program(cl_context, plugin_source(source)).build(options=all_opts)
            except cl.Error as exc:
                raise BackendError(f"building a plugin program ({' '.join(all_opts)}) failed:\n{exc}") from exc
            per_ctx[key] = prog
    return prog


class DeviceFrame:
    """Device buffers of the cameras and of one frame's bit-packed silhouettes.

    Made once per run from the scene's packed cameras; :meth:`update` uploads each frame's
    silhouettes into the same buffer (a blocking copy on ``cl_queue``: kernels enqueued
    before it on that in-order queue have finished reading the previous frame, and the new one
    is complete when it returns). Every array is checked (dtype, C-contiguity, shape) before
    it is uploaded.

    Parameters
    ----------
    cl_context, cl_queue : pyopencl.Context, pyopencl.CommandQueue
        The engine's (``CueContext.cl_context``, ``cl_queue``).
    cameras : CameraPack
        The scene's packed cameras, the ones the frame inputs are packed with
        (``stratapose.backends.packing.inputs.pack_rig(context.rig)``).

    Attributes
    ----------
    cam_f : pyopencl.Buffer
        (C, 32) float32, row stride ``SP_CAM_STRIDE`` = 32 floats (128 bytes): fx, skew, cx, fy,
        cy, k1, k2, p1, p2, k3, R (9, row-major), t (3), centre (3), width, height,
        (fx + fy) / 2, zeros.
    cam_i : pyopencl.Buffer
        (C, 8) int32, row stride ``SP_CAMI_STRIDE`` = 8 ints (32 bytes): width, height, first
        pixel offset, first silhouette word offset, words per row, zeros.
    bits : pyopencl.Buffer
        (n_words,) uint32, the frame's silhouettes (all zero before the first update): pixel
        (x, y) of camera c is bit ``x & 31`` of word ``cam_i[c, 3] + y * cam_i[c, 4] + (x >> 5)``.
        In a tracking run the engine calls :meth:`stage` with each frame's silhouettes; they
        are packed and uploaded the first time a cue reads ``bits`` (or ``args``) in that
        frame, so a run whose cues do not use them pays nothing.
    cameras : CameraPack
        The host copy (``cameras.cam_f``, ``cameras.cam_i``, ``cameras.sizes``).
    n_cameras, n_words : int
    updates : int
        Number of :meth:`update` calls so far.
    """

    def __init__(self, cl_context: Any, cl_queue: Any, cameras: CameraPack) -> None:
        import pyopencl as cl

        if cl_context is None or cl_queue is None:
            raise InputError("DeviceFrame: needs the engine's OpenCL context and queue (None on the NumPy backend)")
        self._cl = cl
        self.cl_context, self.cl_queue = cl_context, cl_queue
        self.cameras = cameras
        self.n_cameras = cameras.n_cameras
        self.n_words = int(cameras.n_words)
        C = self.n_cameras
        cam_f = check_array("DeviceFrame: cameras.cam_f", cameras.cam_f, np.float32, (C, CAM_STRIDE))
        cam_i = check_array("DeviceFrame: cameras.cam_i", cameras.cam_i, np.int32, (C, CAMI_STRIDE))
        mf = cl.mem_flags
        self.cam_f = cl.Buffer(cl_context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=cam_f)
        self.cam_i = cl.Buffer(cl_context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=cam_i)
        self._bits = cl.Buffer(cl_context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                               hostbuf=np.zeros(max(self.n_words, 1), np.uint32))
        self._staged: list[np.ndarray] | None = None
        self.updates = 0

    @property
    def bits(self) -> Any:
        """The silhouette buffer (packing and uploading staged silhouettes first)."""
        if self._staged is not None:
            staged, self._staged = self._staged, None
            self._upload(np.concatenate([pack_bits(np.asarray(s)).ravel() for s in staged])
                         if staged else np.zeros(0, np.uint32))
        return self._bits

    def stage(self, silhouettes: Sequence[np.ndarray]) -> None:
        """Hold one frame's silhouettes ((h, w) per camera, rig order) for upload on first use."""
        if len(silhouettes) != self.n_cameras:
            raise InputError(f"DeviceFrame.stage: {len(silhouettes)} silhouettes for {self.n_cameras} cameras")
        for s, (w, h) in zip(silhouettes, self.cameras.sizes):
            if np.shape(s) != (h, w):
                raise InputError(f"DeviceFrame.stage: a silhouette is {np.shape(s)}, the camera is {(h, w)}")
        self._staged = list(silhouettes)

    @classmethod
    def from_rig(cls, cl_context: Any, cl_queue: Any, rig: CameraRig) -> DeviceFrame:
        """A device frame of a :class:`~stratapose.cameras.rig.CameraRig` (``CueContext.rig``),
        packed as the engine packs it."""
        return cls(cl_context, cl_queue, pack_rig(rig))

    @property
    def args(self) -> tuple[Any, Any, Any]:
        """``(cam_f, cam_i, bits)``: the buffers in the order of the header's arguments."""
        return self.cam_f, self.cam_i, self.bits

    def update(self, frame_inputs: FrameInputs) -> None:
        """Upload one frame's silhouettes from packed frame inputs (a ``FrameInputs``).

        Raises
        ------
        InputError
            When ``frame_inputs.bits`` is not a C-contiguous (n_words,) uint32 array (it was
            packed for other cameras, or is not packed).
        """
        self._staged = None
        self._upload(frame_inputs.bits)

    def _upload(self, bits: np.ndarray) -> None:
        bits = check_array("DeviceFrame.update: frame_inputs.bits", bits, np.uint32, (self.n_words,))
        if self.n_words:
            self._cl.enqueue_copy(self.cl_queue, self._bits, bits, is_blocking=True)
        self.updates += 1


def _points(X: Any, Y: Any, Z: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.asarray(X, np.float32), np.asarray(Y, np.float32), np.asarray(Z, np.float32)


def project_raw(cam: np.ndarray, X: Any, Y: Any, Z: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """NumPy twin of ``sp_project_raw``: ``(front, pu, pv, z)``.

    Parameters
    ----------
    cam : (32,) float32
        One camera's float record (``cameras.cam_f[c]``).
    X, Y, Z : arrays (...,), any float dtype
        World coordinates, converted to float32 (as a kernel reads them).

    Returns
    -------
    front : (...,) bool
        z > 0.
    pu, pv : (...,) float32
        u + 0.5, v + 0.5 (meaningless where not ``front``).
    z : (...,) float32
        Camera depth.
    """
    check_array("project_raw: cam", cam, np.float32, (CAM_STRIDE,))
    return ops.project_raw(cam, *_points(X, Y, Z))


def project(cam: np.ndarray, X: Any, Y: Any, Z: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """NumPy twin of ``sp_project``: ``(ok, ix, iy, z)``.

    Parameters
    ----------
    cam : (32,) float32
        One camera's float record (``cameras.cam_f[c]``).
    X, Y, Z : arrays (...,), any float dtype
        World coordinates, converted to float32.

    Returns
    -------
    ok : (...,) bool
        In front of the camera and in its image.
    ix, iy : (...,) int32
        The pixel ``((int) pu, (int) pv)`` where ``ok``, else 0.
    z : (...,) float32
        Camera depth.
    """
    check_array("project: cam", cam, np.float32, (CAM_STRIDE,))
    return ops.project(cam, *_points(X, Y, Z))


def silhouette_bit(bits: np.ndarray, cami: np.ndarray, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """NumPy twin of ``sp_silhouette_bit`` for in-image pixels: (...,) bool.

    Parameters
    ----------
    bits : (n_words,) uint32
        ``FrameInputs.bits``.
    cami : (8,) int32
        One camera's int record (``cameras.cam_i[c]``).
    ix, iy : (...,) int
        Pixels inside that camera's image (``project``'s, where ``ok``).
    """
    check_array("silhouette_bit: bits", bits, np.uint32, (None,))
    check_array("silhouette_bit: cami", cami, np.int32, (CAMI_STRIDE,))
    return ops.sil_bit(bits, cami, np.asarray(ix, np.int64), np.asarray(iy, np.int64))
