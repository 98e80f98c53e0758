"""The OpenCL backend (PoCL on the CPU).

One context and queue per backend; every program built once per context and option set
(headers inlined, ``#pragma OPENCL FP_CONTRACT OFF``, no fast-math or mad options; PoCL's cache
under the user's cache directory via :func:`stratapose.backends.opencl_env.prepare_pocl`);
kernels fetched once as ``cl.Kernel`` objects with their scalar argument dtypes set once;
explicit local sizes with padded global sizes. Scene arrays are uploaded by ``set_scene``,
frame arrays by ``set_frame``; ``evaluate`` uploads the transforms, launches one kernel per cue
(the overlap+colour variant of kernels/points.cl when both are asked for), reads back and totals
over cameras. Every buffer bound to a queued kernel stays referenced by the backend until the
queue is finished. The body layout (parts and segments per person) is the scene's, passed to
the kernels as arguments, so the programs do not depend on it.
"""

from __future__ import annotations

import logging
import threading
import weakref
from importlib import resources

import numpy as np

from stratapose.backends import bodymap
from stratapose.backends.base import CueBackend
from stratapose.backends.checks import check_array
from stratapose.backends.costs import CueSums
from stratapose.backends.settings import CueSettings
from stratapose.errors import BackendError

log = logging.getLogger(__name__)

BUILD_OPTIONS = ("-cl-fp32-correctly-rounded-divide-sqrt",)
#: Program name -> (source ``kernels/<source>.cl``, its specialising build options, kernels).
#: The three point-cue programs are one source, kernels/points.cl, built once per option set.
PROGRAMS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "overlap": ("points", ("-DSP_OVERLAP=1", "-DSP_COLOUR=0"), ("overlap",)),
    "colour": ("points", ("-DSP_OVERLAP=0", "-DSP_COLOUR=1"), ("colour",)),
    "overlap_colour": ("points", ("-DSP_OVERLAP=1", "-DSP_COLOUR=1"), ("overlap_colour",)),
    "edge": ("edge", (), ("edge", "edge_dt")),
    "gather": ("gather", (), ("gather",)),
}
HEADERS = ("common.h", "vec16.h", "points16.h", "contour.h")

i32, f32 = np.int32, np.float32
#: Built programs per context (several backends on one context, e.g. the runs of one process
#: sharing a Compute, build each program once); an entry goes when its context does.
_programs: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_programs_lock = threading.Lock()
# buffers, then n_people, n_layer, n_particles, n_parts, n_segments, n_cameras, n_grid, n_pix,
# use_occ, use_body (int), margin, kc2, k_black, k_colour, k_hue, k_sat (float), printed (int)
_POINT_SCALARS = [None] * 17 + [i32] * 10 + [f32] * 6 + [i32]
# buffers, then n_people, n_layer, n_particles, n_parts, n_segments, n_cameras, n_ring_total,
# n_pix, use_occ, use_body (int), margin, t_max (float)
_EDGE_SCALARS = [None] * 13 + [i32] * 10 + [f32] * 2
_SCALARS = {"overlap": _POINT_SCALARS, "colour": _POINT_SCALARS, "overlap_colour": _POINT_SCALARS,
            "edge": _EDGE_SCALARS, "edge_dt": _EDGE_SCALARS, "gather": [None] * 3 + [i32, i32, i32]}


def kernel_source(name: str) -> str:
    """Source of ``kernels/<name>.cl`` with the shared headers inlined (so that PoCL's cache key
    covers them)."""
    pkg = resources.files("stratapose.kernels")
    src = (pkg / f"{name}.cl").read_text()
    for h in HEADERS:
        src = src.replace(f'#include "{h}"', (pkg / h).read_text())
    return src


def _round_up(n: int, local: int) -> int:
    return max(local, (n + local - 1) // local * local)


class OpenCLBackend(CueBackend):
    """Cue evaluation with the OpenCL kernels; see :class:`CueBackend`.

    Parameters
    ----------
    settings
        Cue thresholds.
    device
        Substring of the device name to pick (case-insensitive); None: the first device.
    threads
        PoCL worker threads (only effective before the first platform query of the process).
    local_size
        Work-group size (16-64 recommended); global sizes are padded to a multiple.
    compute
        The run's :class:`~stratapose.backends.compute.Compute` (its context and queue); when
        None, one is made from ``device`` and ``threads``.
    """

    name = "opencl"

    def __init__(self, settings: CueSettings | None = None, device: str | None = None,
                 threads: int | None = None, local_size: int = 32, compute=None) -> None:
        super().__init__(settings)
        import pyopencl as cl

        from stratapose.backends.compute import opencl_compute

        if compute is None:
            compute = opencl_compute(device, threads)
        self.cl = cl
        self.compute = compute
        self.cl_device = compute.cl_device
        self.device = compute.device
        self.local_size = int(local_size)
        self.ctx = compute.cl_context
        self.queue = compute.cl_queue
        self._programs: dict[tuple[str, tuple[str, ...]], object] = {}
        self.kernels: dict[str, object] = {}
        for source, options, names in PROGRAMS.values():
            prog = self._program(source, options)
            for k in names:
                kern = cl.Kernel(prog, k)
                kern.set_scalar_arg_dtypes(_SCALARS[k])
                self.kernels[k] = kern
        self._scene_bufs: dict[str, object] = {}
        self._frame_bufs: dict[str, object] = {}
        self._work: dict[str, object] = {}
        self._dummy = self._buffer(np.zeros(1, np.float32))

    def _program(self, source: str, options: tuple[str, ...] = ()):
        """``kernels/<source>.cl`` built for this context with ``options`` (after the common
        ``BUILD_OPTIONS``); built once per context and option set (shared by every backend on the
        context), then taken from the cache."""
        opts = [*BUILD_OPTIONS, *bodymap.build_options(), *options]
        key = (source, tuple(opts))
        prog = self._programs.get(key)
        if prog is None:
            text = kernel_source(source)
            with _programs_lock:
                per_ctx = _programs.setdefault(self.ctx, {})
                prog = per_ctx.get((text, key[1]))
                if prog is None:
                    try:
                        prog = self.cl.Program(self.ctx, text).build(options=opts)
                    except self.cl.Error as exc:
                        raise BackendError(f"building kernels/{source}.cl ({' '.join(opts)}) failed:\n{exc}") \
                            from exc
                    per_ctx[(text, key[1])] = prog
            self._programs[key] = prog
        return prog

    # -- buffers --------------------------------------------------------------------------
    def _buffer(self, host: np.ndarray):
        mf = self.cl.mem_flags
        if host.size == 0:
            host = np.zeros(1, host.dtype)
        return self.cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=host)

    def _scratch(self, key: str, nbytes: int):
        """A reusable device buffer of at least ``nbytes`` (kept in ``self._work``)."""
        buf = self._work.get(key)
        if buf is None or buf.size < nbytes:
            buf = self.cl.Buffer(self.ctx, self.cl.mem_flags.READ_WRITE, max(nbytes, 4))
            self._work[key] = buf
        return buf

    def _upload_scene(self) -> None:
        self.queue.finish()  # old scene buffers may still be bound to queued kernels
        s = self.scene
        b = {"cam_f": s.cameras.cam_f, "cam_i": s.cameras.cam_i, "grid": s.grid.grid,
             "block_seg": s.grid.block_seg, "valid": s.grid.valid, "hsv": s.grid.hsv,
             "part_start": s.grid.part_start}
        if s.rings is not None:
            rb = s.rings.blocked()
            self._ring_total = int(rb.coeffs.shape[1])
            b.update(rings=rb.coeffs, ring_seg=rb.seg, ring_valid=rb.valid, ring_block=rb.part_block)
        self._scene_bufs = {k: self._buffer(v) for k, v in b.items()}
        self._frame_bufs = {}

    def _upload_frame(self) -> None:
        f = self.frame
        b = {"bits": f.bits}
        for k in ("pix", "dist", "occ", "body"):
            if getattr(f, k) is not None:
                b[k] = getattr(f, k)
        self.queue.finish()  # the frame buffers may still be bound to queued kernels
        # device buffers reused from frame to frame (fresh 6 MB allocations cost page faults
        # every frame); the host arrays stay referenced by self.frame until the copies are done
        bufs = {}
        for k in list(b):
            v = b[k] = np.ascontiguousarray(b[k])
            bufs[k] = self._scratch(f"frame:{k}", v.nbytes)
            self.cl.enqueue_copy(self.queue, bufs[k], v, is_blocking=False)
        self._frame_host = b
        self._frame_bufs = bufs

    def _outputs(self, name: str, n: int, k: int):
        """``k`` output buffers of n float32, pre-filled with NaN (unwritten elements show)."""
        bufs = []
        for j in range(k):
            buf = self._scratch(f"{name}{j}", 4 * n)
            self.cl.enqueue_fill_buffer(self.queue, buf, np.float32(np.nan), 0, 4 * n)
            bufs.append(buf)
        return bufs

    def _read(self, bufs, n: int, shape) -> list[np.ndarray]:
        out = []
        for buf in bufs:
            host = np.empty(n, np.float32)
            self.cl.enqueue_copy(self.queue, host, buf, is_blocking=False)
            out.append(host)
        self.queue.finish()
        return [h.reshape(shape) for h in out]

    # -- evaluation -----------------------------------------------------------------------
    def _evaluate(self, cues, transforms, parts, st: CueSettings) -> dict[str, CueSums]:
        cl = self.cl
        people, P = transforms.shape[:2]
        L, C = len(parts), self.scene.cameras.n_cameras
        sb, fb = self._scene_bufs, self._frame_bufs
        n_parts, n_segments = self.scene.n_parts, self.scene.n_segments
        check_array("transforms", transforms, np.float32, (people, P, n_segments, 12))
        tbuf = self._scratch("transforms", transforms.nbytes)
        cl.enqueue_copy(self.queue, tbuf, transforms, is_blocking=False)
        lp = np.asarray(parts, np.int32)
        lbuf = self._scratch("layer", lp.nbytes)
        cl.enqueue_copy(self.queue, lbuf, lp, is_blocking=False)
        G = self.scene.grid.grid.shape[1]
        n_pix = self.scene.cameras.n_pix
        use_occ = int(self.frame.occ is not None)
        occ = fb.get("occ", self._dummy)
        use_body = int(self.frame.body is not None)
        body = fb.get("body", self._dummy)
        margin, kc2 = float(st.occlusion_margin), float(np.float32(st.k_contour) * np.float32(st.k_contour))
        colour_args = (float(st.k_black), float(st.k_colour), float(st.k_hue), float(st.k_saturation),
                       int(st.printed))
        ls = self.local_size
        n_oc = people * L * P
        g_oc = (_round_up(n_oc, ls),)
        results: dict[str, tuple[str, list]] = {}
        want_o, want_c = "overlap" in cues, "colour" in cues
        if want_o or want_c:  # one launch of the points.cl variant of the cues asked for
            kname = "overlap_colour" if want_o and want_c else "overlap" if want_o else "colour"
            o_outs = self._outputs("o", n_oc, 2) if want_o else [self._dummy] * 2
            c_outs = self._outputs("c", n_oc, 2) if want_c else [self._dummy] * 2
            self.kernels[kname](
                self.queue, g_oc, (ls,), tbuf, sb["grid"], sb["block_seg"], sb["valid"], sb["hsv"],
                sb["part_start"], lbuf, sb["cam_f"], sb["cam_i"], fb["bits"], fb.get("pix", self._dummy), occ,
                body, *o_outs, *c_outs, people, L, P, n_parts, n_segments, C, G, n_pix, use_occ, use_body,
                margin, kc2, *colour_args)
            if want_o:
                results["overlap"] = ("oc", o_outs)
            if want_c:
                results["colour"] = ("oc", c_outs)
        n_e = people * L * C * P
        dist = fb.get("dist", self._dummy)
        for cue, kname, image in (("edge", "edge", fb["bits"]), ("edge-dt", "edge_dt", dist)):
            if cue not in cues:
                continue
            outs = self._outputs(kname, n_e, 2)
            self.kernels[kname](self.queue, (_round_up(n_e, ls),), (ls,), tbuf, sb["rings"], sb["ring_seg"],
                                sb["ring_valid"], sb["ring_block"], lbuf, sb["cam_f"], sb["cam_i"],
                                image, occ, body, *outs, people, L, P, n_parts, n_segments, C, self._ring_total, n_pix,
                                use_occ, use_body, margin, float(st.t_max))
            results[cue] = ("e", outs)
        out: dict[str, CueSums] = {}
        for cue in cues:
            kind, bufs = results[cue]
            if kind == "oc":
                s, n = self._read(bufs, n_oc, (people, L, P))
                out[cue] = CueSums(s.astype(np.float64), n.astype(np.float64))
            else:
                s, n = self._read(bufs, n_e, (people, L, C, P))
                out[cue] = CueSums.from_per_camera(s, n)
        return out

    def warm_up(self) -> None:
        """Launch every kernel the scene and frame allow once, with one particle, so that PoCL
        compiles them now (it compiles per kernel and local size at the first launch)."""
        if self.scene is None or self.frame is None:
            return
        T = np.zeros((self.scene.n_people, 1, self.scene.n_segments, 12), np.float32)
        T[..., [0, 4, 8]] = 1.0
        runs = [["overlap"]]
        if self.scene.grid.has_colour and self.frame.pix is not None:
            runs += [["colour"], ["overlap", "colour"]]
        if self.scene.rings is not None:
            runs.append(["edge"])
            if self.frame.dist is not None:
                runs.append(["edge-dt"])
        for cues in runs:
            self.evaluate(cues, T, (0,))
