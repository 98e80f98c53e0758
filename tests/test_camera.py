"""Camera and CameraRig: projection against OpenCV, inverse mappings, validation, rig access."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError


def random_camera(rng: np.random.Generator, name: str = "cam", distortion: bool = True) -> Camera:
    """A plausible camera: focal 400-2000 px, moderate OpenCV distortion, random pose."""
    w, h = int(rng.integers(320, 2000)), int(rng.integers(240, 2000))
    fx = rng.uniform(400, 2000)
    cx, cy = w / 2 + rng.uniform(-40, 40), h / 2 + rng.uniform(-40, 40)
    K = np.array([[fx, 0, cx], [0, fx * rng.uniform(0.98, 1.02), cy], [0, 0, 1]])
    if distortion:
        dist = rng.uniform(-1, 1, size=5) * [0.3, 0.1, 2e-3, 2e-3, 0.02]  # k1 k2 p1 p2 k3
    else:
        dist = np.zeros(5)
    return Camera.from_rvec(name, (w, h), K, dist, rng.normal(size=3), rng.normal(size=3) * 2)


def points_in_view(rng: np.random.Generator, cam: Camera, shape: tuple[int, ...]) -> np.ndarray:
    """World points (*shape, 3) in front of ``cam`` whose pinhole (undistorted) image is inside the image."""
    z = rng.uniform(0.5, 10.0, size=shape)
    K = np.asarray(cam.K)
    lo = -K[:2, 2] / K[[0, 1], [0, 1]]
    hi = (np.asarray(cam.size) - K[:2, 2]) / K[[0, 1], [0, 1]]
    xy = rng.uniform(lo, hi, size=shape + (2,)) * z[..., None]
    xc = np.concatenate([xy, z[..., None]], axis=-1)
    R, t = np.asarray(cam.R), np.asarray(cam.t)
    return np.einsum("ji,...j->...i", R, xc - t)  # R^T (xc - t)


def cv2_project(cam: Camera, X: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.t, cam.K, cam.dist)
    return uv.reshape(X.shape[:-1] + (2,))


# -- projection -----------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_project_matches_opencv(seed):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    X = points_in_view(rng, cam, (500,))
    np.testing.assert_allclose(cam.project(X), cv2_project(cam, X), rtol=0, atol=1e-6)
    Xp = points_in_view(rng, cam, (7, 40))
    uv = cam.project(Xp)
    assert uv.shape == (7, 40, 2)
    np.testing.assert_allclose(uv, cv2_project(cam, Xp), rtol=0, atol=1e-6)
    assert cam.project(X[0]).shape == (2,)


def test_project_with_only_tangential_or_k3_terms():
    rng = np.random.default_rng(11)
    base = random_camera(rng)
    for dist in ([0, 0, 0.01, 0, 0], [0, 0, 0, -0.01, 0], [0, 0, 0, 0, 0.05], [0.1, 0, 0, 0, 0]):
        cam = Camera(base.name, base.size, base.K, dist, base.R, base.t)
        X = points_in_view(rng, cam, (200,))
        np.testing.assert_allclose(cam.project(X), cv2_project(cam, X), rtol=0, atol=1e-6)


def test_depth_and_P_match_homogeneous_multiplication():
    rng = np.random.default_rng(3)
    cam = random_camera(rng, distortion=False)
    X = points_in_view(rng, cam, (300,))
    Xh = np.concatenate([X, np.ones((300, 1))], axis=1)
    K = np.asarray(cam.K)
    Rt = np.hstack([np.asarray(cam.R), np.asarray(cam.t)[:, None]])
    np.testing.assert_allclose(cam.P, K @ Rt, rtol=1e-15, atol=1e-12)
    x = Xh @ (K @ Rt).T
    np.testing.assert_allclose(cam.depth(X), x[:, 2], rtol=1e-12)
    np.testing.assert_allclose(cam.project(X), x[:, :2] / x[:, 2:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cam.to_camera(X), Xh @ Rt.T, rtol=0, atol=1e-12)


def test_centre_and_rvec():
    rng = np.random.default_rng(4)
    cam = random_camera(rng)
    R, t = np.asarray(cam.R), np.asarray(cam.t)
    np.testing.assert_allclose(R @ cam.centre + t, 0, atol=1e-12)
    np.testing.assert_allclose(cv2.Rodrigues(cam.rvec)[0], R, atol=1e-15)
    plain = Camera("p", cam.size, cam.K, cam.dist, cam.R, cam.t)  # rvec computed from R
    np.testing.assert_allclose(cv2.Rodrigues(plain.rvec)[0], R, atol=1e-14)


def test_points_behind_have_negative_depth():
    rng = np.random.default_rng(5)
    cam = random_camera(rng)
    X = points_in_view(rng, cam, (50,))
    behind = 2 * cam.centre - X  # mirror through the camera centre
    assert np.all(cam.depth(X) > 0) and np.all(cam.depth(behind) < 0)


# -- inverse mappings -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_backproject_and_rays_round_trip(seed):
    rng = np.random.default_rng(100 + seed)
    cam = random_camera(rng)
    X = points_in_view(rng, cam, (6, 80))
    uv = cam.project(X)
    np.testing.assert_allclose(cam.backproject(uv, cam.depth(X)), X, rtol=0, atol=1e-6)
    d = cam.rays(uv)
    assert d.shape == (6, 80, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1, atol=1e-12)
    s = np.linalg.norm(X - cam.centre, axis=-1, keepdims=True)
    np.testing.assert_allclose(cam.centre + s * d, X, rtol=0, atol=1e-6)


def test_undistort_matches_opencv_iterated():
    rng = np.random.default_rng(7)
    cam = random_camera(rng)
    w, h = cam.size
    uv = rng.uniform([0, 0], [w, h], size=(400, 2))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, R=np.eye(3), P=np.eye(3), criteria=crit)
    np.testing.assert_allclose(cam.undistort(uv), ref.reshape(-1, 2), rtol=0, atol=1e-9)


def test_undistort_outside_invertible_region_is_nan():
    # xd = x (1 - 0.5 r^2) never exceeds 0.544 in radius: a pixel further out has no pre-image
    K = [[500, 0, 500], [0, 500, 500], [0, 0, 1]]
    cam = Camera("c", (1000, 1000), K, [-0.5, 0, 0, 0, 0], np.eye(3), [0, 0, 0])
    xy = cam.undistort(np.array([[500 + 0.8 * 500, 500.0], [500 + 0.3 * 500, 500.0]]))
    assert np.isnan(xy[0]).all() and np.isfinite(xy[1]).all()


def test_in_image_follows_pixel_centre_rule():
    cam = Camera("c", (4, 3), np.diag([10.0, 10.0, 1.0]), np.zeros(5), np.eye(3), np.zeros(3))
    uv = np.array([[-0.5, 0], [-0.51, 0], [3.49, 0], [3.5, 0], [0, -0.5], [0, 2.49], [0, 2.5]])
    np.testing.assert_array_equal(cam.in_image(uv), [True, False, True, False, True, True, False])


# -- validation -----------------------------------------------------------------------------------
GOOD = dict(
    name="left",
    size=(640, 480),
    K=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
    dist=np.zeros(5),
    R=np.eye(3),
    t=np.zeros(3),
)
BAD = {
    "K shape": dict(K=np.eye(2)),
    "K NaN": dict(K=np.array([[500.0, 0, np.nan], [0, 500, 240], [0, 0, 1]])),
    "fx zero": dict(K=np.array([[0.0, 0, 320], [0, 500, 240], [0, 0, 1]])),
    "fy negative": dict(K=np.array([[500.0, 0, 320], [0, -500, 240], [0, 0, 1]])),
    "skew": dict(K=np.array([[500.0, 1, 320], [0, 500, 240], [0, 0, 1]])),
    "dist shape": dict(dist=np.zeros(8)),
    "dist inf": dict(dist=[np.inf, 0, 0, 0, 0]),
    "R scaled": dict(R=np.eye(3) * 1.001),
    "R reflection": dict(R=np.diag([1.0, 1, -1])),
    "R shape": dict(R=np.eye(4)),
    "t shape": dict(t=np.zeros(4)),
    "t text": dict(t=["a", "b", "c"]),
    "size zero": dict(size=(0, 480)),
    "size float": dict(size=(640.0, 480)),
    "size three": dict(size=(640, 480, 3)),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_camera_is_an_error_naming_it(case):
    with pytest.raises(CalibrationError, match="'left'"):
        Camera(**{**GOOD, **BAD[case]})


def test_small_rotation_error_is_accepted_and_four_coefficients_mean_k3_zero():
    rng = np.random.default_rng(8)
    R = cv2.Rodrigues(rng.normal(size=3))[0] + rng.normal(size=(3, 3)) * 1e-8
    cam = Camera(**{**GOOD, "R": R, "dist": [0.1, 0.01, 0.001, 0.002]})
    np.testing.assert_array_equal(cam.dist, [0.1, 0.01, 0.001, 0.002, 0.0])


def test_camera_is_frozen_and_read_only():
    K = GOOD["K"].copy()
    cam = Camera(**{**GOOD, "K": K})
    K[0, 0] = 1.0  # the camera holds its own copy
    assert cam.K[0, 0] == 500.0
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cam.name = "other"
    assert cam.K.dtype == np.float64 and cam.dist.shape == (5,)


# -- rig ------------------------------------------------------------------------------------------
def make_rig(seed: int, n: int) -> CameraRig:
    rng = np.random.default_rng(seed)
    return CameraRig([random_camera(rng, f"c{i:02d}") for i in range(n)])


def test_rig_project_shapes_and_per_camera_values():
    rig = make_rig(20, 13)
    rng = np.random.default_rng(21)
    # 13 x 3 points, 3 in view of each camera, in 3 "particles"
    Xp = np.concatenate([points_in_view(rng, cam, (3, 3)) for cam in rig], axis=1)
    X = Xp[0]
    uv, uvp = rig.project(X), rig.project(Xp)
    assert uv.shape == (13, 39, 2) and uvp.shape == (13, 3, 39, 2)
    assert rig.depth(X).shape == (13, 39) and rig.depth(Xp).shape == (13, 3, 39)
    for c, cam in enumerate(rig):
        ref = cv2_project(cam, Xp)
        ok = (cam.depth(Xp) > 0) & cam.in_image(ref)  # where the model is meant to be used
        assert ok.sum() >= 6
        np.testing.assert_allclose(uvp[c][ok], ref[ok], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(uvp[c], cam.project(Xp))
        np.testing.assert_array_equal(rig.depth(Xp)[c], cam.depth(Xp))
        np.testing.assert_allclose(rig.depth(Xp)[c], (Xp @ np.asarray(cam.R).T + cam.t)[..., 2], atol=1e-12)


def test_rig_access_and_select():
    rig = make_rig(22, 12)
    assert len(rig) == 12 and rig.names == tuple(f"c{i:02d}" for i in range(12))
    assert [c.name for c in rig] == list(rig.names)
    assert rig[3] is rig["c03"] and rig[-1].name == "c11"
    sub = rig.select(["c07", "c02"])
    assert sub.names == ("c07", "c02") and sub[0] is rig["c07"]
    with pytest.raises(CalibrationError, match=r"'nope'.*'c00'.*'c11'"):
        rig.select(["c01", "nope"])
    with pytest.raises(CalibrationError, match="c11"):
        rig["nope"]
    with pytest.raises(CalibrationError, match="more than once"):
        rig.select(["c01", "c01"])


def test_rig_rejects_duplicate_names_and_empty():
    cam = make_rig(23, 1)[0]
    with pytest.raises(CalibrationError, match="more than once"):
        CameraRig([cam, cam])
    with pytest.raises(CalibrationError):
        CameraRig([])


def test_packed_float32():
    rig = make_rig(24, 5)
    packed = rig.packed_float32()
    expect = {"K": (5, 3, 3), "dist": (5, 5), "R": (5, 3, 3), "t": (5, 3), "size": (5, 2)}
    assert {k: v.shape for k, v in packed.items()} == expect
    for key, value in packed.items():
        assert value.flags.c_contiguous
        assert value.dtype == (np.int32 if key == "size" else np.float32)
        for c, cam in enumerate(rig):
            want = np.asarray(cam.size) if key == "size" else np.asarray(getattr(cam, key), dtype=np.float32)
            np.testing.assert_array_equal(value[c], want)
