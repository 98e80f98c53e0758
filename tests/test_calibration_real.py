"""The calibration readers on the real calibrations in ../shared/data (skipped when it is absent).

The checks are physical statements about each studio, not numbers copied from the files.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.cameras.calibration.load import detect_format, load_calibration

pytestmark = pytest.mark.realdata

SNAPSHOT_CAMERAS = ["00_03", "00_06", "00_12", "00_13", "00_23"]


def ray_round_trip_error(rig, rng: np.random.Generator) -> float:
    """Largest distance (m) between points along pixel rays 0.5-8 m away and their backprojections."""
    worst = 0.0
    for cam in rig:
        w, h = cam.size
        uv = rng.uniform([-0.5, -0.5], [w - 0.5, h - 0.5], size=(2000, 2))
        uv[:4] = [[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]]  # corners
        s = rng.uniform(0.5, 8.0, size=(2000, 1))
        X = cam.centre + s * cam.rays(uv)
        assert np.all(cam.depth(X) > 0)
        np.testing.assert_allclose(cam.project(X), uv, rtol=0, atol=1e-6)
        back = cam.backproject(cam.project(X), cam.depth(X))
        worst = max(worst, float(np.abs(back - X).max()))
    return worst


def assert_matches_opencv(rig, X: np.ndarray) -> None:
    for c, cam in enumerate(rig):
        ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.t, cam.K, cam.dist)
        np.testing.assert_allclose(rig.project(X)[c], ref.reshape(-1, 2), rtol=0, atol=1e-6)


# -- Surrey ---------------------------------------------------------------------------------------
def test_surrey(shared):
    path = shared("real", "surrey-bluescreen", "calibration.txt")
    assert detect_format(path) == "surrey"
    rig = load_calibration(path)
    assert rig.names == tuple(f"cam{i}" for i in range(8))
    assert all(cam.size == (1920, 1080) for cam in rig)
    # world Y is up: every camera hangs above the floor (Y = 0) and its image "down" points down
    assert all(cam.centre[1] > 1.0 for cam in rig)
    assert all(cam.R[1, 1] < 0 for cam in rig)  # camera +y (image down) in world has negative Y
    # every camera sees the floor near the origin, in front of it and inside its image
    floor = np.array([[0, 0, 0], [0.3, 0, 0.3], [-0.3, 0, 0.3], [0.3, 0, -0.3], [-0.3, 0, -0.3]], float)
    uv = rig.project(floor)
    assert np.all(rig.depth(floor) > 0)
    for c, cam in enumerate(rig):
        assert cam.in_image(uv[c]).all(), (cam.name, uv[c])
    assert_matches_opencv(rig, floor)
    # ... and the floor below the performer, who stands near X = 2.4, Z = 1.4 (where a voxel
    # hull carved from the keyed masks of the 8 views lies: tests/test_segmentation_real.py)
    below = np.array([[2.4, 0, 1.4], [2.2, 0, 1.2], [2.6, 0, 1.2], [2.2, 0, 1.6], [2.6, 0, 1.6]], float)
    uv = rig.project(below)
    assert np.all(rig.depth(below) > 0)
    for c, cam in enumerate(rig):
        assert cam.in_image(uv[c]).all(), (cam.name, uv[c])
    assert ray_round_trip_error(rig, np.random.default_rng(0)) < 1e-6


# -- Panoptic -------------------------------------------------------------------------------------
def test_panoptic(shared):
    path = shared("real", "panoptic-snapshots", "camera_parameters.json")
    assert detect_format(path) == "panoptic"
    rig = load_calibration(path)
    assert len(rig) == 31 and all(cam.size == (1920, 1080) for cam in rig)
    assert set(SNAPSHOT_CAMERAS) <= set(rig.names)
    # metres: the HD cameras sit on a dome about 2-3.5 m from its centre
    centres = np.array([cam.centre for cam in rig])
    radius = np.linalg.norm(centres - centres.mean(axis=0), axis=1)
    assert np.all((radius > 1.8) & (radius < 3.5)), radius
    # world y is down and the floor is near y = 0: every camera is above it (y < 0) and its
    # optical axis crosses the others near the vertical through the origin, 0.5-2 m above the floor
    assert np.all(centres[:, 1] < 0)
    A, b = np.zeros((3, 3)), np.zeros(3)
    for cam in rig:
        axis = cam.R[2]
        M = np.eye(3) - np.outer(axis, axis)
        A, b = A + M, b + M @ cam.centre
    meet = np.linalg.solve(A, b)
    assert np.hypot(meet[0], meet[2]) < 0.3 and -2.0 < meet[1] < -0.5, meet
    # a point 1 m above the floor at the centre is in front of and inside every snapshot camera
    point = np.array([[0.0, -1.0, 0.0]])
    snaps = rig.select(SNAPSHOT_CAMERAS)
    assert np.all(snaps.depth(point) > 0)
    uv = snaps.project(point)
    assert all(cam.in_image(uv[c]).all() for c, cam in enumerate(snaps)), uv
    assert_matches_opencv(snaps, np.array([[0.0, -1.0, 0.0], [0.5, -0.2, 0.5], [-0.4, -1.7, 0.3]]))
    assert ray_round_trip_error(snaps, np.random.default_rng(1)) < 1e-6


# -- Pose2Sim -------------------------------------------------------------------------------------
def read_trc_first_frame(path) -> np.ndarray:
    """The first frame's markers (M, 3) of a TRC file, in the calibration's world (Z_trc, X_trc, Y_trc)."""
    row = path.read_text().splitlines()[5].split("\t")
    markers = np.array([float(v) for v in row[2:] if v.strip()]).reshape(-1, 3)
    return markers[:, [2, 0, 1]]


def test_pose2sim(shared):
    path = shared("real", "pose2sim-demo", "calibration", "Calib_qualisys.toml")
    assert detect_format(path) == "anipose"
    rig = load_calibration(path)
    assert rig.names == ("cam_01", "cam_02", "cam_03", "cam_04")
    assert all(cam.size == (1088, 1920) for cam in rig)
    # Pose2Sim's own triangulation of the person (21 keypoints) is in front of and inside every view
    trc = shared("real", "pose2sim-demo", "balancing-trial", "pose-3d", "S00_P00_T01_BalancingTrial_0-100.trc")
    X = read_trc_first_frame(trc)
    assert X.shape == (21, 3)
    assert np.all(rig.depth(X) > 0)
    uv = rig.project(X)
    assert all(cam.in_image(uv[c]).all() for c, cam in enumerate(rig))
    assert_matches_opencv(rig, X)
    assert ray_round_trip_error(rig, np.random.default_rng(2)) < 1e-6


def test_pose2sim_round_trips_through_the_writer(shared, tmp_path):
    from stratapose.cameras.calibration.anipose import write_anipose

    rig = load_calibration(shared("real", "pose2sim-demo", "calibration", "Calib_qualisys.toml"))
    write_anipose(rig, tmp_path / "calib.toml")
    assert load_calibration(tmp_path / "calib.toml") == rig

