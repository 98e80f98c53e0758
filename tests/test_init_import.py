"""Start poses imported from other tools: TRC files (a reader written here from the format's
description: tab-separated header lines, Frame# from 1, X/Y/Z per marker) and frame objects."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stratapose.body.layout import JOINTS
from stratapose.cli import main
from stratapose.errors import InputError
from stratapose.scene.frame_objects import joints_array
from stratapose.tracking.init_import import joints_from_markers, parse_axes, read_trc, start_pose_from_trc

HALPE = ["RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "Neck", "Head", "Nose", "RShoulder", "RElbow",
         "RWrist", "LShoulder", "LElbow", "LWrist"]


def write_trc(path: Path, names, data, units="m", first=1):
    """A TRC file as Pose2Sim writes one; data (F, M, 3) in ``units``."""
    F, M = data.shape[:2]
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"60\t60\t{F}\t{M}\t{units}\t60\t0\t{F}",
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(M)), ""]
    for f in range(F):
        cells = [str(first + f), repr(f / 60)] + [repr(float(v)) for v in data[f].ravel()]
        lines.append("\t".join(cells))
    path.write_text("\n".join(lines) + "\n")


def test_trc_round_trip_with_axes_units_and_frame_numbers(tmp_path):
    rng = np.random.default_rng(4)
    world = rng.normal(0, 0.5, (3, len(HALPE), 3))  # metres, the scene's axes
    file_xyz = np.empty_like(world)  # the file's axes: world = (Z, X, Y) of the file
    file_xyz[..., 2], file_xyz[..., 0], file_xyz[..., 1] = world[..., 0], world[..., 1], world[..., 2]
    write_trc(tmp_path / "a.trc", HALPE, file_xyz * 1000.0, units="mm")
    names, frames, data, units = read_trc(tmp_path / "a.trc")
    assert names == HALPE and frames.tolist() == [1, 2, 3] and units == "mm"
    np.testing.assert_allclose(data, file_xyz, atol=1e-9)
    obj = start_pose_from_trc(tmp_path / "a.trc", 2, "pat", axes="z,x,y")
    got = joints_array(obj, "pat")
    w = world[2]
    i = {n: k for k, n in enumerate(HALPE)}
    np.testing.assert_allclose(got[JOINTS.index("pelvis")], (w[i["LHip"]] + w[i["RHip"]]) / 2, atol=1e-9)
    np.testing.assert_allclose(got[JOINTS.index("thorax")], (w[i["LShoulder"]] + w[i["RShoulder"]]) / 2, atol=1e-9)
    np.testing.assert_allclose(got[JOINTS.index("head")], (w[i["Head"]] + w[i["Nose"]]) / 2, atol=1e-9)
    np.testing.assert_allclose(got[JOINTS.index("r_wrist")], w[i["RWrist"]], atol=1e-9)
    with pytest.raises(InputError, match=r"no row with Frame# 9"):
        start_pose_from_trc(tmp_path / "a.trc", 8, "pat")


def test_axes_and_marker_errors():
    np.testing.assert_array_equal(parse_axes("-y,x,z")[0], [1, 0, 2])
    np.testing.assert_array_equal(parse_axes("-y,x,z")[1], [-1, 1, 1])
    for bad in ("x,y", "x,x,z", "x,y,w"):
        with pytest.raises(InputError, match="--axes"):
            parse_axes(bad)
    with pytest.raises(InputError, match=r"no markers for \['l_wrist'"):
        joints_from_markers([n for n in HALPE if n != "LWrist"], np.zeros((14, 3)), "halpe")


def test_init_from_a_frame_object_file(tmp_path):
    scene = tmp_path / "s"
    assert main(["synth", str(scene), "--num-frames", "3", "--cameras", "2", "--size", "160x120",
                 "--no-progress"]) == 0
    truth = [json.loads(x) for x in (scene / "groundtruth.jsonl").read_text().splitlines()]
    (scene / "init.json").unlink()
    assert main(["init", str(scene), "--from", str(scene / "groundtruth.jsonl"), "--frame", "1"]) == 0
    got = json.loads((scene / "init.json").read_text())
    assert got["frame"] == 1
    np.testing.assert_allclose(joints_array(got, "alice"), joints_array(truth[1], "alice"))
    assert (scene / "init-sheet.png").is_file()


@pytest.mark.realdata
def test_init_from_the_pose2sim_trc(shared, tmp_path):
    root = shared("real", "pose2sim-demo")
    trc = shared("real", "pose2sim-demo", "balancing-trial", "pose-3d", "S00_P00_T01_BalancingTrial_0-100.trc")
    scene = tmp_path / "p2s"
    assert main(["scene", "new", str(scene), "--calibration", str(root / "calibration" / "Calib_qualisys.toml"),
                 "--frames", str(root / "balancing-trial" / "videos" / "cam{index1:02d}.mp4"), "--size-policy", "pad",
                 "--up", "+z"]) == 0
    assert main(["init", str(scene), "--from", str(trc), "--axes", "z,x,y"]) == 0
    import stratapose

    sc = stratapose.load_scene(scene)
    joints = joints_array(json.loads((scene / "init.json").read_text()), "person1")
    names, _, data, _ = read_trc(trc)
    ankle = data[0, names.index("RAnkle")][[2, 0, 1]]  # world = (Z, X, Y) of the TRC, Frame# 1 = frame 0
    np.testing.assert_allclose(joints[JOINTS.index("r_ankle")], ankle, atol=1e-12)
    for cam in sc.rig:  # every joint lands inside every portrait view
        uv = cam.project(joints)
        w, h = cam.size
        assert np.all((uv[:, 0] > 0) & (uv[:, 0] < w) & (uv[:, 1] > 0) & (uv[:, 1] < h)), cam.name
    assert 1.3 < joints[JOINTS.index("head"), 2] - joints[[JOINTS.index("l_ankle"), JOINTS.index("r_ankle")], 2].mean() < 1.8
