"""The synthetic studio: camera ring geometry and the `synth` command's scene folders."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.synth.studio import camera_ring


def _cv_project(cam, X: np.ndarray) -> np.ndarray:
    """Pixels of world points X (N, 3) by OpenCV (independent of Camera.project)."""
    rvec, _ = cv2.Rodrigues(np.asarray(cam.R, float))
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), rvec, np.asarray(cam.t, float), np.asarray(cam.K), np.asarray(cam.dist))
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("n", [1, 3, 5, 8, 12])
def test_ring_geometry(n):
    rig = camera_ring(n, size=(640, 480), rng=np.random.default_rng(n))
    assert len(rig) == n and len(set(rig.names)) == n
    centres = np.array([c.centre for c in rig])
    # on a ring of radius ~4 m about the z axis, ~2.5 m up
    np.testing.assert_allclose(np.hypot(centres[:, 0], centres[:, 1]), 4.0, atol=0.15)
    np.testing.assert_allclose(centres[:, 2], 2.5, atol=0.15)
    # evenly spaced in azimuth (small jitter)
    az = np.sort(np.arctan2(centres[:, 1], centres[:, 0]) % (2 * np.pi))
    gaps = np.diff(np.concatenate([az, az[:1] + 2 * np.pi]))
    np.testing.assert_allclose(gaps, 2 * np.pi / n, atol=0.1)
    for cam in rig:
        R = np.asarray(cam.R)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        # world up +z appears as image "up" (camera -y), and the camera looks down at the centre
        assert R[1] @ np.array([0, 0, 1.0]) < -0.8
        uv = _cv_project(cam, np.array([[0.0, 0.0, 1.0]]))[0]
        assert abs(uv[0] - 319.5) < 0.1 * 640 and abs(uv[1] - 239.5) < 0.1 * 480
        k1, k2, p1, p2, k3 = cam.dist
        assert -0.1 <= k1 <= -0.05 and 0 <= k2 <= 0.02 and abs(p1) < 1e-3 and abs(p2) < 1e-3 and k3 == 0


@pytest.mark.parametrize("n,size", [(3, (160, 120)), (5, (640, 480)), (12, (320, 240))])
def test_action_circle_in_view(n, size):
    """A person (up to 2.2 m, 0.3 m around the body centre) anywhere in the 3 m circle is in every view."""
    rng = np.random.default_rng(1)
    rig = camera_ring(n, size=size, rng=np.random.default_rng(7))
    r = 1.5 * np.sqrt(rng.uniform(0, 1, 4000)) + rng.uniform(0, 0.3, 4000)
    a = rng.uniform(0, 2 * np.pi, 4000)
    X = np.stack([r * np.cos(a), r * np.sin(a), rng.uniform(0.0, 2.2, 4000)], axis=1)
    w, h = size
    for cam in rig:
        assert (X @ np.asarray(cam.R)[2] + cam.t[2] > 0.5).all()
        uv = _cv_project(cam, X)
        inside = (uv[:, 0] + 0.5 >= 0) & (uv[:, 0] + 0.5 < w) & (uv[:, 1] + 0.5 >= 0) & (uv[:, 1] + 0.5 < h)
        assert inside.all(), f"{cam.name}: {np.count_nonzero(~inside)} points outside the image"
        # the person is not tiny either: the circle spans at least a third of the image height
        assert np.ptp(uv[:, 1]) > h / 3


def test_ring_rays_invert_projection_at_the_corners():
    """The distortion stays invertible over the whole image (rays of corner pixels reproject)."""
    cam = camera_ring(4, rng=np.random.default_rng(3))[0]
    corners = np.array([[0.0, 0.0], [639.0, 0.0], [0.0, 479.0], [639.0, 479.0], [319.5, 239.5]])
    d = cam.rays(corners)
    assert np.isfinite(d).all()
    X = cam.centre + 3.0 * d
    np.testing.assert_allclose(_cv_project(cam, X), corners, atol=1e-6)


def test_ring_seeded():
    a = camera_ring(5, rng=np.random.default_rng(0))
    b = camera_ring(5, rng=np.random.default_rng(0))
    c = camera_ring(5, rng=np.random.default_rng(1))
    assert a == b and a != c


@pytest.mark.parametrize("bad", [dict(n=0), dict(n=2.5), dict(n=3, size=(8, 8)), dict(n=3, radius=1.0)])
def test_ring_bad_input(bad):
    with pytest.raises(InputError):
        camera_ring(**bad)
