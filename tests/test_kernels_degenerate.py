"""Degenerate input and bad arrays: the conventions' rules, clear errors (both backends)."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from stratapose.backends.factory import make_backend
from stratapose.backends.costs import CueSums, part_costs
from stratapose.backends.packing.frame import pack_frame
from stratapose.backends.packing.inputs import SceneInputs, pack_rig
from stratapose.bench.fixtures import body_case
from stratapose.backends.reference.backend import NumpyBackend
from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import BackendError, InputError, NoDeviceError

CUES = ["overlap", "colour", "edge", "edge-dt"]
LAYERS = [(0,), (1, 2, 3, 4)]


def _opencl(**kw):
    from stratapose.backends.opencl import OpenCLBackend

    try:
        return OpenCLBackend(**kw)
    except NoDeviceError as exc:  # pragma: no cover - machines without OpenCL; a build failure raises
        pytest.skip(f"no OpenCL device: {exc}")


@pytest.fixture(scope="module")
def case():
    return body_case(1, cameras=3, particles=13, size=(161, 121), rng=np.random.default_rng(5), odd_camera=False)


@pytest.fixture(scope="module", params=["opencl", "numpy"])
def backend(request):
    return _opencl() if request.param == "opencl" else NumpyBackend()


def _evaluate(backend, scene, frame, T):
    backend.set_scene(scene)
    backend.set_frame(frame)
    return [backend.evaluate(CUES, T, parts) for parts in LAYERS]


def _with_extra_camera(case, cam: Camera, sil: np.ndarray, image: np.ndarray):
    rig = CameraRig(list(case.rig) + [cam])
    scene = SceneInputs(pack_rig(rig), case.scene.grid, case.scene.rings)
    frame = pack_frame(scene.cameras, case.silhouettes + [sil], case.images + [image], distance=True)
    return scene, frame


def _assert_same_totals(a, b):
    for ra, rb in zip(a, b):
        for cue in CUES:
            np.testing.assert_array_equal(ra[cue].count, rb[cue].count)
            np.testing.assert_allclose(ra[cue].sum, rb[cue].sum, rtol=0, atol=1e-6 * ra[cue].count.max())


def test_camera_behind_everything_contributes_nothing(case, backend):
    c0 = case.rig[0]
    flip = np.diag([-1.0, 1.0, -1.0])  # turned around: every body point is behind it (z <= 0)
    cam = Camera("away", c0.size, c0.K, c0.dist, flip @ c0.R, flip @ c0.t)
    assert (cam.depth(np.asarray(case.params)[:, :3]) < 0).all()
    w, h = c0.size
    full = np.ones((h, w), np.uint8)  # all silhouette: would make every point "inside" if used
    scene, frame = _with_extra_camera(case, cam, full, case.images[0])
    base = _evaluate(backend, case.scene, case.frame, case.transforms)
    extra = _evaluate(backend, scene, frame, case.transforms)
    _assert_same_totals(base, extra)
    for res in extra:
        assert (res["edge"].per_camera_count[:, :, 3] == 0).all()


def test_camera_seeing_no_point_inside_its_image_contributes_nothing(case, backend):
    c0 = case.rig[0]
    K = np.array(c0.K)
    K[0, 2] += 5000.0  # the body projects far right of the image
    cam = Camera("aside", c0.size, K, c0.dist, c0.R, c0.t)
    w, h = c0.size
    scene, frame = _with_extra_camera(case, cam, np.zeros((h, w), np.uint8), case.images[0])
    _assert_same_totals(_evaluate(backend, case.scene, case.frame, case.transforms),
                        _evaluate(backend, scene, frame, case.transforms))


def test_empty_silhouettes_give_overlap_and_edge_cost_one(case, backend):
    empty = [np.zeros_like(s) for s in case.silhouettes]
    frame = pack_frame(case.scene.cameras, empty, case.images, distance=True)
    res = _evaluate(backend, case.scene, frame, case.transforms)
    normal = _evaluate(backend, case.scene, case.frame, case.transforms)
    for r, n in zip(res, normal):
        for cue in ("overlap", "edge", "edge-dt"):
            assert r[cue].count.min() > 0
            np.testing.assert_array_equal(part_costs(r[cue]), 1.0)
            assert part_costs(n[cue]).min() < 1.0  # with the silhouettes they are not all 1
        # colour does not look at silhouettes
        np.testing.assert_array_equal(r["colour"].sum, n["colour"].sum)
        np.testing.assert_array_equal(r["colour"].count, n["colour"].count)


def test_no_samples_cost_one():
    s = CueSums(np.array([[[0.0, 3.0]]]), np.array([[[0.0, 4.0]]]))
    np.testing.assert_array_equal(part_costs(s), [[[1.0, 0.75]]])


@pytest.mark.parametrize("bad, words", [
    (lambda T: T.astype(np.float64), ["transforms", "float32", "float64"]),
    (lambda T: np.concatenate([T, T], axis=1)[:, ::2], ["transforms", "contiguous"]),
    (lambda T: T[:, :, :12], ["transforms", "shape", "13"]),
    (lambda T: np.concatenate([T, T], axis=0), ["transforms", "shape"]),
    (lambda T: T.tolist(), ["transforms", "numpy array"]),
])
def test_bad_transforms_are_clear_errors(case, backend, bad, words):
    backend.set_scene(case.scene)
    backend.set_frame(case.frame)
    with pytest.raises(InputError) as err:
        backend.evaluate(CUES, bad(case.transforms), (0,))
    for w in words:
        assert w in str(err.value)


def test_bad_cues_and_parts(case, backend):
    backend.set_scene(case.scene)
    backend.set_frame(case.frame)
    with pytest.raises(InputError, match="unknown cue"):
        backend.evaluate(["silhouette"], case.transforms, (0,))
    with pytest.raises(InputError, match="parts"):
        backend.evaluate(["overlap"], case.transforms, (0, 5))
    with pytest.raises(InputError, match="parts"):
        backend.evaluate(["overlap"], case.transforms, ())


def test_bad_frame_arrays(case):
    cams = case.scene.cameras
    sils = list(case.silhouettes)
    sils[1] = sils[1][:, :-1]
    with pytest.raises(InputError, match=r"silhouettes\[1\].*expected shape"):
        pack_frame(cams, sils)
    occ = [[np.full(s.shape, np.inf) for s in case.silhouettes]]  # float64
    with pytest.raises(InputError, match=r"occluders\[0\]\[0\].*float32.*float64"):
        pack_frame(cams, case.silhouettes, occluders=occ)
    with pytest.raises(InputError, match="images"):
        pack_frame(cams, case.silhouettes, images=case.images[:2])
    other = body_case(1, cameras=2, particles=3, size=(99, 77), rng=np.random.default_rng(1), odd_camera=False)
    b = NumpyBackend()
    b.set_scene(case.scene)
    with pytest.raises(InputError, match="frame.bits.*expected shape"):
        b.set_frame(other.frame)


def test_bad_scene_arrays(case):
    g = case.scene.grid
    bad = dataclasses.replace(g, grid=g.grid.astype(np.float64))
    with pytest.raises(InputError, match="grid.grid.*float32"):
        SceneInputs(case.scene.cameras, bad)
    bad = dataclasses.replace(g, grid=np.asfortranarray(g.grid))
    with pytest.raises(InputError, match="grid.grid.*contiguous"):
        SceneInputs(case.scene.cameras, bad)


def test_missing_inputs_are_clear_errors(case, backend):
    scene = SceneInputs(case.scene.cameras, case.scene.grid, None)
    backend.set_scene(scene)
    backend.set_frame(pack_frame(scene.cameras, case.silhouettes))
    with pytest.raises(InputError, match="contour rings"):
        backend.evaluate(["edge"], case.transforms, (0,))
    with pytest.raises(InputError, match="without images"):
        backend.evaluate(["colour"], case.transforms, (0,))


def test_no_device_is_a_backend_error(caplog):
    from stratapose.backends.opencl import OpenCLBackend

    with pytest.raises(BackendError, match="no OpenCL device"):
        OpenCLBackend(device="no-such-device-xyz")
    with pytest.raises(BackendError):
        make_backend("opencl", device="no-such-device-xyz")
    with caplog.at_level(logging.WARNING):
        b = make_backend("auto", device="no-such-device-xyz")
    assert b.name == "numpy"
    assert "NumPy" in caplog.text


def test_build_failure_reports_the_log(monkeypatch):
    from stratapose.backends import opencl

    _opencl()  # skips without a device
    monkeypatch.setattr(opencl, "kernel_source", lambda name: "__kernel void broken(__global float* a) { a[0] = undefined_name; }")
    with pytest.raises(BackendError) as err:
        opencl.OpenCLBackend()
    assert "failed" in str(err.value) and "undefined_name" in str(err.value)
