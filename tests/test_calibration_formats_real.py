"""The bouguet and qualisys readers on real calibrations (the ``shared`` fixture; skipped when absent).

Checks against independent computations: cv2.projectPoints, the foreground masks of the
PARSEC frame, and the anipose TOML that Pose2Sim wrote from the same Qualisys file.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.cameras.calibration.load import detect_format, load_calibration

pytestmark = pytest.mark.realdata

PARSEC = ("real", "parsec-bodytrack-frame")
POSE2SIM = ("real", "pose2sim-demo", "calibration")


def assert_matches_opencv(rig, X: np.ndarray) -> None:
    for c, cam in enumerate(rig):
        ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.t, cam.K, cam.dist)
        np.testing.assert_allclose(rig.project(X)[c], ref.reshape(-1, 2), rtol=0, atol=1e-6)


def parsec_rig(shared):
    paths = [shared(*PARSEC, "CALIB", f"Camera{i}.cal") for i in range(1, 5)]
    assert detect_format(paths) == "bouguet"
    sizes = {}
    for i in range(1, 5):
        img = cv2.imread(str(shared(*PARSEC, f"CAM{i}", "image0000.bmp")), cv2.IMREAD_GRAYSCALE)
        sizes[f"Camera{i}"] = (img.shape[1], img.shape[0])
    return load_calibration(paths, size=sizes)


def test_parsec_bouguet(shared):
    rig = parsec_rig(shared)
    assert rig.names == ("Camera1", "Camera2", "Camera3", "Camera4")
    assert all(cam.size == (640, 480) for cam in rig)
    # millimetres -> metres: four cameras in the corners of an office, about 2.5 m up
    centres = np.array([cam.centre for cam in rig])
    assert np.all((centres[:, 2] > 2.0) & (centres[:, 2] < 3.0)), centres
    assert np.all(np.linalg.norm(centres[:, :2] - centres[:, :2].mean(axis=0), axis=1) < 4.0)
    # a visual hull from the benchmark's foreground maps: room points that are foreground in
    # every view form one person, standing on the floor (z = 0) and about 1.6 m tall
    masks = [cv2.imread(str(shared(*PARSEC, f"FG{i}", "image0000.bmp")), cv2.IMREAD_GRAYSCALE) for i in range(1, 5)]
    g = np.stack(np.meshgrid(np.linspace(-1.5, 2, 36), np.linspace(-1.5, 2, 36), np.linspace(0, 2.2, 23),
                             indexing="ij"), -1).reshape(-1, 3)
    inside_all = np.ones(len(g), bool)
    for c, (cam, m) in enumerate(zip(rig, masks)):
        uv = np.round(rig.project(g)[c]).astype(int)
        ok = cam.in_image(uv) & (cam.depth(g) > 0)
        fg = np.zeros(len(g), bool)
        fg[ok] = m[uv[ok, 1], uv[ok, 0]] > 0
        inside_all &= fg
    hull = g[inside_all]
    assert len(hull) > 50
    assert hull[:, 2].min() < 0.15 and 1.3 < hull[:, 2].max() < 2.0, (hull.min(0), hull.max(0))
    assert np.ptp(hull[:, 0]) < 1.5 and np.ptp(hull[:, 1]) < 1.5
    assert_matches_opencv(rig, hull)


def test_parsec_without_size_is_an_error(shared):
    from stratapose.errors import CalibrationError

    with pytest.raises(CalibrationError, match=r"Camera1\.cal: camera 'Camera1': the image size is unknown"):
        load_calibration(shared(*PARSEC, "CALIB", "Camera1.cal"))


def test_qualisys_qca_reprojects_like_pose2sims_toml(shared):
    qca = shared(*POSE2SIM, "Calib.qca.txt")
    assert detect_format(qca) == "qualisys"
    rig = load_calibration(qca)
    toml = load_calibration(shared(*POSE2SIM, "Calib_qualisys.toml"))
    assert rig.names == toml.names and [c.size for c in rig] == [c.size for c in toml]
    # random points in front of the cameras, inside their images, 1-7 m away
    rng = np.random.default_rng(0)
    worst = 0.0
    for cam in toml:
        w, h = cam.size
        uv = rng.uniform([-0.5, -0.5], [w - 0.5, h - 0.5], size=(5000, 2))
        X = cam.backproject(uv, rng.uniform(1.0, 7.0, size=5000))
        c = toml.names.index(cam.name)
        assert np.all(rig.depth(X)[c] > 0)
        worst = max(worst, float(np.linalg.norm(rig[c].project(X) - cam.project(X), axis=-1).max()))
    assert worst < 1.0, worst  # Pose2Sim's own conversion: equal to rounding (about 1e-11 px)
    assert_matches_opencv(rig, rng.uniform(-1, 1, size=(50, 3)) + [0, 0, 1])
