"""CSV and NPZ exports read back with the standard library's csv module and numpy.load, and
compared with poses.jsonl read with json; and ``--smooth`` against scipy.signal.filtfilt
with a Butterworth design from scipy.signal.butter, each run of present frames on its own.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from export_helpers import JOINTS15, read_poses, tracked_take, with_absent, z_up_to_y_up
from stratapose.cli import main

signal = pytest.importorskip("scipy.signal")

ABSENT = {"bob": [3]}


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    _, out = tracked_take(tmp_path_factory)
    return out, with_absent(out, tmp_path_factory.mktemp("gappy") / "track", ABSENT)


def lines_of(out):
    return [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]


def test_csv_rows(take, tmp_path):
    out, gappy = take
    dest = tmp_path / "csv"
    assert main(["export", str(gappy), "--format", "csv", "--units", "mm", "--up", "y", "--frames", "2:6",
                 "-o", str(dest)]) == 0
    with open(dest / "poses.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(int(r["frame"]), r["person"]) for r in rows] == [(f, p) for f in range(2, 7) for p in ("alice", "bob")]
    run = json.loads((out / "run.json").read_text())
    lines = {o["frame"]: o for o in lines_of(out)}
    for r in rows:
        f, pid = int(r["frame"]), r["person"]
        assert float(r["time_s"]) == pytest.approx(f / 25.0)
        if f in ABSENT.get(pid, []):
            assert r["absent"] == "1" and r["pelvis.x"] == "" and r["params.torso.x"] == ""
            continue
        entry = lines[f]["people"][pid]
        assert r["absent"] == "0"
        got = np.array([[float(r[f"{j}.{a}"]) for a in "xyz"] for j in JOINTS15])
        want = 1000.0 * z_up_to_y_up(np.array([entry["joints"][j] for j in JOINTS15]))
        assert np.abs(got - want).max() < 1e-9
        assert [float(r[f"params.{n}"]) for n in run["bodies"][pid]["params"]] == entry["params"]
        assert {p: float(r[f"confidence.{p}"]) for p in entry["confidence"]} == entry["confidence"]
        assert [p for p in entry["confidence"] if r[f"lost.{p}"] == "1"] == entry["lost"]


def test_npz_arrays_and_axes(take, tmp_path):
    out, gappy = take
    dest = tmp_path / "npz"
    assert main(["export", str(gappy), "--format", "npz", "-o", str(dest)]) == 0
    with np.load(dest / "poses.npz") as z:  # allow_pickle=False: strings are plain arrays
        assert z["joints_axes"].tolist() == ["frame", "person", "joint", "xyz"]
        assert z["params_axes"].tolist() == ["frame", "person", "param"]
        assert z["lost_axes"].tolist() == ["frame", "person", "part"]
        assert z["people"].tolist() == ["alice", "bob"] and z["joint_names"].tolist() == list(JOINTS15)
        assert z["frames"].tolist() == list(range(8)) and str(z["units"]) == "m"
        frames, joints = read_poses(gappy / "poses.jsonl")
        for k, pid in enumerate(["alice", "bob"]):
            np.testing.assert_array_equal(z["joints"][:, k], joints[pid])  # world frame, metres, exact
            np.testing.assert_array_equal(z["absent"][:, k], np.isnan(joints[pid][:, 0, 0]))
        params = np.array([o["people"]["alice"]["params"] for o in lines_of(out)])
        np.testing.assert_array_equal(z["params"][:, 0], params)


def test_smooth_matches_scipy_filtfilt_per_run(take, tmp_path):
    out, gappy = take
    dest = tmp_path / "smooth"
    before_export = (gappy / "poses.jsonl").read_bytes()
    assert main(["export", str(gappy), "--format", "npz", "--smooth", "6", "-o", str(dest)]) == 0
    b, a = signal.butter(2, 6.0 / 12.5)
    _, joints = read_poses(gappy / "poses.jsonl")
    with np.load(dest / "poses.npz") as z:
        smoothed = z["joints"]
        assert float(z["smooth_hz"]) == 6.0
    alice = signal.filtfilt(b, a, joints["alice"], axis=0, padlen=7)  # 8 frames: scipy's 9 shortened
    np.testing.assert_allclose(smoothed[:, 0], alice, rtol=0, atol=1e-12)
    # bob is absent at frame 3: frames 0-2 and 4-7 are filtered separately (padding shortened
    # to the run's length minus one, as scipy allows), the gap stays empty
    before = signal.filtfilt(b, a, joints["bob"][:3], axis=0, padlen=2)
    after = signal.filtfilt(b, a, joints["bob"][4:], axis=0, padlen=3)
    np.testing.assert_allclose(smoothed[:3, 1], before, rtol=0, atol=1e-12)
    np.testing.assert_allclose(smoothed[4:, 1], after, rtol=0, atol=1e-12)
    assert np.isnan(smoothed[3, 1]).all()
    assert not np.allclose(smoothed[:, 0], joints["alice"], atol=1e-4)  # the filter did something
    assert (gappy / "poses.jsonl").read_bytes() == before_export  # never applied to poses.jsonl


def test_smooth_bvh_hands_and_feet_on_smoothed_tracks(take, tmp_path):
    """With --smooth the BVH keeps the person's bone lengths and puts wrists and ankles on the
    smoothed tracks (two-bone IK): checked with bvhio's forward kinematics against scipy."""
    bvhio = pytest.importorskip("bvhio")
    out, _ = take
    dest = tmp_path / "bvh"
    assert main(["export", str(out), "--format", "bvh", "--smooth", "8", "--person", "alice", "-o", str(dest)]) == 0
    assert json.loads((dest / "alice.bvh.json").read_text())["smooth_hz"] == 8.0
    b, a = signal.butter(2, 8.0 / 12.5)
    _, joints = read_poses(out / "poses.jsonl")
    want = 100.0 * z_up_to_y_up(signal.filtfilt(b, a, joints["alice"], axis=0, padlen=7))
    root = bvhio.readAsHierarchy(str(dest / "alice.bvh"))
    lengths = json.loads((out / "run.json").read_text())["bodies"]["alice"]["lengths"]
    bones = {("l_shoulder", "l_elbow"): "upper_arm", ("l_elbow", "l_wrist"): "forearm", ("r_hip", "r_knee"): "thigh",
             ("r_knee", "r_ankle"): "shin"}
    for k in range(8):
        root.loadPose(k)
        got = {j.Name: np.array(j.PositionWorld) for j, _, _ in root.layout()}
        for (p, c), key in bones.items():
            assert np.linalg.norm(got[c] - got[p]) == pytest.approx(100.0 * lengths[key], abs=1e-4)
        for name in ("l_wrist", "r_wrist", "l_ankle", "r_ankle"):
            assert np.linalg.norm(got[name] - want[k, JOINTS15.index(name)]) < 0.1  # 1 mm
