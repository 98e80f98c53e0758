"""The public OpenCL plugin helpers: header projection, silhouette lookup, build_program, DeviceFrame.

A kernel that uses only ``stratapose_plugin.h`` (tests/kernels/plugin_project.cl) projects
random world points through the cameras of a jittered synth rig and three cameras with strong
random distortion (k3, p1, p2 too). Its pixels must equal the engine's NumPy projection bit for
bit (in-image flags, pixel indices, pu, pv, z), lie within 1e-3 px of ``cv2.projectPoints``,
and its silhouette bits must be those of the numpy silhouettes.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.backends.packing.frame import pack_frame
from stratapose.backends.packing.inputs import pack_rig
from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import BackendError, InputError, NoDeviceError
from stratapose.plugin import opencl as spcl
from stratapose.synth.studio import camera_ring

KERNEL = Path(__file__).parent / "kernels" / "plugin_project.cl"
LOCAL = 32


@pytest.fixture(scope="module")
def engine():
    """The engine's OpenCL backend (its context and queue are the plugins')."""
    from stratapose.backends.opencl import OpenCLBackend

    try:
        return OpenCLBackend()
    except NoDeviceError as exc:  # pragma: no cover - machines without OpenCL; a build failure raises
        pytest.skip(f"no OpenCL device: {exc}")


def _rig(rng: np.random.Generator) -> CameraRig:
    ring = list(camera_ring(4, size=(203, 151), rng=rng))
    extra = []
    for i, base in enumerate(ring[:3]):  # strong distortion, every coefficient, another size
        w, h = (160, 120) if i else (97, 211)
        f = 0.8 * w
        K = np.array([[f, 0.0, w / 2 + rng.uniform(-3, 3)], [0.0, f * 1.02, h / 2 + rng.uniform(-3, 3)], [0, 0, 1]])
        dist = np.array([rng.uniform(-0.3, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.01, 0.01),
                         rng.uniform(-0.01, 0.01), rng.uniform(-0.05, 0.05)])
        extra.append(Camera(f"strong{i}", (w, h), K, dist, base.R, base.t))
    return CameraRig(ring + extra)


def _points(rig: CameraRig, rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """World points (n, 3): the action volume, far points (some behind cameras), and points
    back-projected from just inside and outside the image borders of every camera."""
    inner = rng.uniform([-2, -2, 0], [2, 2, 2.2], (n // 2, 3))
    far = rng.normal(0, 5, (n // 4, 3))
    edge = []
    for cam in rig:
        w, h = cam.size
        m = n // (4 * len(rig))
        u = np.where(rng.random(m) < 0.5, rng.uniform(-0.5 - 1e-3, -0.5 + 1e-3, m), rng.uniform(w - 0.5 - 1e-3, w - 0.5 + 1e-3, m))
        v = rng.uniform(-0.5, h - 0.5, m)
        uv = np.stack([u, v], -1)
        swap = rng.random(m) < 0.5  # half on the top and bottom borders
        uv[swap, 0] = rng.uniform(-0.5, w - 0.5, swap.sum())
        uv[swap, 1] = np.where(rng.random(swap.sum()) < 0.5, -0.5, h - 0.5) + rng.uniform(-1e-3, 1e-3, swap.sum())
        xn = cv2.undistortPoints(uv[:, None], cam.K, cam.dist,
                                 criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)).reshape(-1, 2)
        d = rng.uniform(2, 6, m)
        xc = np.stack([xn[:, 0] * d, xn[:, 1] * d, d], -1)
        edge.append((xc - cam.t) @ cam.R)  # R^T (x - t)
    X = np.concatenate([inner, far, *edge])
    return X.astype(np.float32)


def _run(engine, X: np.ndarray, rig: CameraRig, sils: list[np.ndarray]):
    import pyopencl as cl

    ctx, queue = engine.ctx, engine.queue
    cams = pack_rig(rig)
    device = spcl.DeviceFrame(ctx, queue, cams)
    device.update(pack_frame(cams, sils))
    prog = spcl.build_program(ctx, KERNEL.read_text())
    n, C = len(X), cams.n_cameras
    mf = cl.mem_flags
    xbuf = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.ascontiguousarray(X.T))
    dtypes = (np.int32, np.int32, np.int32, np.int32, np.float32, np.float32, np.float32, np.int32)
    outs = [np.empty((C, n), d) for d in dtypes]
    bufs = [cl.Buffer(ctx, mf.WRITE_ONLY, o.nbytes) for o in outs]
    kern = cl.Kernel(prog, "plugin_project")
    kern.set_scalar_arg_dtypes([None, np.int32, np.int32] + [None] * 11)
    glob = -(-C * n // LOCAL) * LOCAL
    kern(queue, (glob,), (LOCAL,), xbuf, n, C, *device.args, *bufs)
    for o, b in zip(outs, bufs):
        cl.enqueue_copy(queue, o, b)
    return cams, dict(zip(("ok", "ix", "iy", "front", "pu", "pv", "z", "sil"), outs))


@pytest.fixture(scope="module")
def projected(engine):
    rng = np.random.default_rng(2024)
    rig = _rig(rng)
    X = _points(rig, rng)
    sils = [(rng.random((c.size[1], c.size[0])) < 0.5).astype(np.uint8) for c in rig]
    cams, out = _run(engine, X, rig, sils)
    return rig, X, sils, cams, out


def test_header_projection_is_the_engines_bit_for_bit(projected):
    rig, X, sils, cams, out = projected
    for c in range(len(rig)):
        cam = cams.cam_f[c]
        front, pu, pv, z = spcl.project_raw(cam, X[:, 0], X[:, 1], X[:, 2])
        ok, ix, iy, z2 = spcl.project(cam, X[:, 0], X[:, 1], X[:, 2])
        np.testing.assert_array_equal(out["front"][c], front.astype(np.int32))
        np.testing.assert_array_equal(out["ok"][c], ok.astype(np.int32))
        np.testing.assert_array_equal(out["ix"][c], ix)
        np.testing.assert_array_equal(out["iy"][c], iy)
        np.testing.assert_array_equal(out["z"][c], z)
        # bit for bit where in front (behind, the values are formal)
        np.testing.assert_array_equal(out["pu"][c][front].view(np.uint32), pu[front].view(np.uint32))
        np.testing.assert_array_equal(out["pv"][c][front].view(np.uint32), pv[front].view(np.uint32))
        assert ok.sum() > 200 and (~ok).sum() > 50  # both kinds are exercised
    assert (out["front"] == 0).sum() > 0  # some points behind some camera


def test_header_projection_matches_opencv(projected):
    rig, X, sils, cams, out = projected
    near_border = 0
    for c, cam in enumerate(rig):
        uv, _ = cv2.projectPoints(X.astype(np.float64), cam.rvec, cam.t, cam.K, cam.dist)
        uv = uv.reshape(-1, 2)
        ok = out["ok"][c].astype(bool)
        np.testing.assert_allclose(out["pu"][c][ok] - 0.5, uv[ok, 0], rtol=0, atol=1e-3)
        np.testing.assert_allclose(out["pv"][c][ok] - 0.5, uv[ok, 1], rtol=0, atol=1e-3)
        # the conventions' rule on OpenCV's pixels, away from the borders (1e-3 px)
        w, h = cam.size
        pu, pv = uv[:, 0] + 0.5, uv[:, 1] + 0.5
        front = (X.astype(np.float64) @ cam.R.T + cam.t)[:, 2] > 0
        margin = np.minimum.reduce([np.abs(pu), np.abs(pu - w), np.abs(pv), np.abs(pv - h)])
        clear = margin > 1e-3
        near_border += int((~clear & front).sum())
        want = front & (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
        np.testing.assert_array_equal(ok[clear | ~front], want[clear | ~front])
        np.testing.assert_array_equal(out["ix"][c][ok & clear], np.floor(pu[ok & clear]).astype(np.int32))
        np.testing.assert_array_equal(out["iy"][c][ok & clear], np.floor(pv[ok & clear]).astype(np.int32))
    assert near_border > 20  # the border points landed within 1e-3 px of a border


def test_silhouette_lookup(projected):
    rig, X, sils, cams, out = projected
    bits = pack_frame(cams, sils).bits
    for c in range(len(rig)):
        ok = out["ok"][c].astype(bool)
        ix, iy = out["ix"][c][ok], out["iy"][c][ok]
        np.testing.assert_array_equal(out["sil"][c][ok], sils[c][iy, ix])
        np.testing.assert_array_equal(spcl.silhouette_bit(bits, cams.cam_i[c], ix, iy), sils[c][iy, ix] == 1)
        assert np.all(out["sil"][c][~ok] == -1)


def test_device_frame_updates_and_checks(engine):
    import pyopencl as cl

    rig = camera_ring(2, size=(70, 40))
    cams = pack_rig(rig)
    device = spcl.DeviceFrame.from_rig(engine.ctx, engine.queue, rig)
    assert device.n_cameras == 2 and device.n_words == cams.n_words == 2 * 40 * 3
    sils = [np.zeros((40, 70), np.uint8), np.ones((40, 70), np.uint8)]
    frame = pack_frame(cams, sils)
    device.update(frame)
    back = np.empty(cams.n_words, np.uint32)
    cl.enqueue_copy(engine.queue, back, device.bits)
    np.testing.assert_array_equal(back, frame.bits)
    assert device.updates == 1
    with pytest.raises(InputError, match="dtype uint32, got int64"):
        device.update(type(frame)(frame.bits.astype(np.int64)))
    with pytest.raises(InputError, match="shape"):
        device.update(type(frame)(frame.bits[:-1].copy()))
    with pytest.raises(InputError, match="C-contiguous"):
        device.update(type(frame)(np.repeat(frame.bits, 2)[::2]))
    with pytest.raises(InputError, match="OpenCL context"):
        spcl.DeviceFrame(None, None, cams)


def test_build_program_is_cached_and_checks_options(engine):
    src = '#include "stratapose_plugin.h"\n__kernel void k(__global float* o) { o[0] = SP_PLUGIN_API; }\n'
    a = spcl.build_program(engine.ctx, src)
    assert spcl.build_program(engine.ctx, src) is a
    assert spcl.build_program(engine.ctx, src, ("-DX=1",)) is not a
    with pytest.raises(InputError, match="-cl-mad-enable"):
        spcl.build_program(engine.ctx, src, ["-cl-mad-enable"])
    with pytest.raises(InputError, match="sequence of strings"):
        spcl.build_program(engine.ctx, src, "-DX=1")
    # the header goes in front when not included; line numbers stay the source's
    bad = "__kernel void k(__global float* o)\n{\n    o[0] = undeclared_name;\n}\n"
    with pytest.raises(BackendError, match=r"(?s)plugin program.*:3:"):
        spcl.build_program(engine.ctx, bad)
    assert spcl.header_source() in spcl.plugin_source(bad)


def test_header_is_package_data():
    from importlib import resources

    text = (resources.files("stratapose.kernels") / spcl.HEADER).read_text()
    assert f"#define SP_PLUGIN_API {spcl.PLUGIN_OPENCL_API}" in text
    assert "#pragma OPENCL FP_CONTRACT OFF" in text
    assert "../shared" not in text
