"""BVH export read back by two independent readers from the package registry.

``bvhio`` parses the file and poses it with its own forward kinematics; the ``bvh`` package
only parses, and the forward kinematics is written here with scipy's ``Rotation`` from the
BVH semantics (world = parent world, then OFFSET, then the channels' rotations in the
order listed). Both must give the joints of poses.jsonl within 1 mm at every frame.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from export_helpers import JOINTS15, read_poses, tracked_take, with_absent, z_up_to_y_up
from stratapose.cli import main

bvhio = pytest.importorskip("bvhio")
bvh = pytest.importorskip("bvh")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

TOL_M = 1e-3


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    return tracked_take(tmp_path_factory)


@pytest.fixture(scope="module")
def exported(take, tmp_path_factory):
    _, out = take
    dest = tmp_path_factory.mktemp("bvh") / "bvh"
    assert main(["export", str(out), "--format", "bvh", "-o", str(dest)]) == 0
    return dest


def bvhio_positions(path) -> dict[str, np.ndarray]:
    """Joint name -> (F, 3) world positions from bvhio's forward kinematics."""
    root = bvhio.readAsHierarchy(str(path))
    n = len(bvhio.readAsBvh(str(path)).Root.Keyframes)
    out: dict[str, list] = {}
    for k in range(n):
        root.loadPose(k)
        for joint, _, _ in root.layout():
            out.setdefault(joint.Name, []).append(list(joint.PositionWorld))
    return {name: np.array(v) for name, v in out.items()}


def bvh_package_positions(path) -> dict[str, np.ndarray]:
    """Joint name -> (F, 3) world positions: the ``bvh`` package's parse, FK written here."""
    mocap = bvh.Bvh(path.read_text())
    joints = mocap.get_joints_names()
    out = {name: np.zeros((mocap.nframes, 3)) for name in joints}
    for k in range(mocap.nframes):
        world: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for name in joints:
            channels = mocap.joint_channels(name)
            values = mocap.frame_joint_channels(k, name, channels)
            rot = [c for c in channels if c.endswith("rotation")]
            angles = [values[channels.index(c)] for c in rot]
            R = Rotation.from_euler("".join(c[0] for c in rot), angles, degrees=True).as_matrix()  # intrinsic
            offset = np.array(mocap.joint_offset(name))
            parent = mocap.joint_parent(name)
            if parent is None:
                pos = np.array([values[channels.index(f"{a}position")] for a in "XYZ"]) + offset
                world[name] = (R, pos)
            else:
                Rp, tp = world[parent.name]
                world[name] = (Rp @ R, tp + Rp @ offset)
            out[name][k] = world[name][1]
    return out


def expected(out, pid: str) -> np.ndarray:
    """(F, 15, 3) poses.jsonl joints in the BVH's frame: Y-up, centimetres."""
    _, joints = read_poses(out / "poses.jsonl")
    return 100.0 * z_up_to_y_up(joints[pid])


@pytest.mark.parametrize("reader", [bvhio_positions, bvh_package_positions], ids=["bvhio", "bvh"])
def test_bvh_reproduces_tracked_joints(take, exported, reader):
    _, out = take
    for pid in ("alice", "bob"):
        want = expected(out, pid)
        got = reader(exported / f"{pid}.bvh")
        assert got["neck"].shape == (len(want), 3)
        for j, name in enumerate(JOINTS15):
            err = np.linalg.norm(got[name] - want[:, j], axis=-1) / 100.0
            assert err.max() < TOL_M, (pid, name, err.max())
        assert np.linalg.norm(got["neck"] - want[:, 1], axis=-1).max() / 100.0 < TOL_M


def test_bvh_header_and_sidecar(take, exported):
    _, out = take
    mocap = bvh.Bvh((exported / "alice.bvh").read_text())
    assert mocap.get_joints_names()[0] == "pelvis"
    assert mocap.joint_channels("pelvis") == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                              "Yrotation"]
    assert all(mocap.joint_channels(n) == ["Zrotation", "Xrotation", "Yrotation"]
               for n in mocap.get_joints_names()[1:])
    assert float(next(mocap.root.filter("Frame")).value[2]) == pytest.approx(1 / 25.0)
    run = json.loads((out / "run.json").read_text())
    lengths = run["bodies"]["alice"]["lengths"]
    assert np.linalg.norm(mocap.joint_offset("l_elbow")) == pytest.approx(100 * lengths["upper_arm"], abs=1e-5)
    assert np.linalg.norm(mocap.joint_offset("r_knee")) == pytest.approx(100 * lengths["thigh"], abs=1e-5)
    side = json.loads((exported / "alice.bvh.json").read_text())
    assert side["rotation_order"] == "ZXY" and side["units"] == "cm" and side["up"] == "y"
    assert side["absent_frames"] == []
    lost = [o["frame"] for o in map(json.loads, (out / "poses.jsonl").read_text().splitlines())
            if o["people"]["alice"]["lost"]]
    assert sorted(int(f) for f in side["lost"]) == lost


def test_bvh_z_up_millimetres(take, tmp_path):
    _, out = take
    dest = tmp_path / "z"
    assert main(["export", str(out), "--format", "bvh", "--up", "z", "--units", "mm", "--person", "bob",
                 "-o", str(dest)]) == 0
    assert sorted(p.name for p in dest.iterdir()) == ["bob.bvh", "bob.bvh.json", "export.json"]
    _, joints = read_poses(out / "poses.jsonl")
    got = bvh_package_positions(dest / "bob.bvh")  # the scene is Z-up: the world frame unchanged
    for j, name in enumerate(JOINTS15):
        assert np.linalg.norm(got[name] / 1000.0 - joints["bob"][:, j], axis=-1).max() < TOL_M


def test_bvh_absent_frames_held_and_listed(take, tmp_path):
    _, out = take
    gappy = with_absent(out, tmp_path / "gappy", {"alice": [0], "bob": [3, 4]})
    dest = tmp_path / "bvh"
    assert main(["export", str(gappy), "--format", "bvh", "-o", str(dest)]) == 0
    side = json.loads((dest / "bob.bvh.json").read_text())
    assert side["absent_frames"] == [3, 4]
    assert json.loads((dest / "alice.bvh.json").read_text())["absent_frames"] == [0]
    got = bvhio_positions(dest / "bob.bvh")
    want = expected(out, "bob")
    held = [0, 1, 2, 2, 2, 5, 6, 7]  # absent frames hold the last present frame
    first = [1, 1, 2, 3, 4, 5, 6, 7]  # a leading gap holds the first present frame
    for j, name in enumerate(JOINTS15):
        assert np.linalg.norm(got[name] - want[held, j], axis=-1).max() / 100.0 < TOL_M
    got_a = bvhio_positions(dest / "alice.bvh")
    want_a = expected(out, "alice")
    assert np.linalg.norm(got_a["l_wrist"] - want_a[first, 5], axis=-1).max() / 100.0 < TOL_M


def test_bvh_neck25_head_rotation(take, tmp_path):
    """neck-25: the head's tracked rotation (params [22:25], twist included) is the neck
    joint's local rotation, and the joints still match within 1 mm."""
    scene, _ = take
    cfg = tmp_path / "tracker.toml"
    cfg.write_text('[tracker]\nbody_model = "neck-25"\nparticles = 40\n')
    out = tmp_path / "track"
    assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--frames", "0:3", "--no-progress"]) == 0
    dest = tmp_path / "bvh"
    assert main(["export", str(out), "--format", "bvh", "--person", "alice", "-o", str(dest)]) == 0
    got = bvh_package_positions(dest / "alice.bvh")
    want = expected(out, "alice")
    for j, name in enumerate(JOINTS15):
        assert np.linalg.norm(got[name] - want[:, j], axis=-1).max() / 100.0 < TOL_M, name
    mocap = bvh.Bvh((dest / "alice.bvh").read_text())
    params = [json.loads(x)["people"]["alice"]["params"] for x in (out / "poses.jsonl").read_text().splitlines()]
    for k, p in enumerate(params):
        zxy = mocap.frame_joint_channels(k, "neck", ["Zrotation", "Xrotation", "Yrotation"])
        neck = Rotation.from_euler("ZXY", zxy, degrees=True).as_matrix()
        np.testing.assert_allclose(neck, Rotation.from_rotvec(p[22:25]).as_matrix(), atol=1e-7)
        assert np.linalg.norm(p[22:25]) > 1e-4  # a head that does turn
