"""BVH reader, its forward kinematics, and retargeting onto the 15 joints."""

from __future__ import annotations

import re

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.synth.bvh import BvhError, parse_bvh, read_bvh
from stratapose.synth.retarget import (
    HEAD_CENTRE_FRACTION,
    HEAD_HEIGHT_RATIO,
    LEG_RATIO,
    SKELETONS,
    detect_skeleton,
    person_from_joints,
    place,
    resample,
    retarget,
    to_up,
    up_rotation,
)

J = {n: i for i, n in enumerate(("pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder",
                                 "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"))}


def chain(root_channels: str, child_channels: str, frames: list[str], child_offset="1 0 0") -> str:
    """root -> child -> end site (offset 1 0 0), one motion line per frame."""
    nr, nc = len(root_channels.split()), len(child_channels.split())
    return f"""HIERARCHY
ROOT root
{{
  OFFSET 0 0 0
  CHANNELS {nr} {root_channels}
  JOINT child
  {{
    OFFSET {child_offset}
    CHANNELS {nc} {child_channels}
    End Site
    {{
      OFFSET 1 0 0
    }}
  }}
}}
MOTION
Frames: {len(frames)}
Frame Time: 0.04
""" + "\n".join(frames) + "\n"


# ---------------------------------------------------------------- hand-computed answers


def test_root_z_rotation_90_moves_child_to_y():
    b = parse_bvh(chain("Xposition Yposition Zposition Zrotation", "Zrotation", ["1 2 3 90 0"]))
    p = b.world_positions()[0]
    assert b.names == ("root", "child", "child_End")
    assert list(b.end_sites) == [False, False, True]
    np.testing.assert_allclose(p[0], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(p[1], [1, 3, 3], atol=1e-12)  # (1,0,0) turned to (0,1,0)
    np.testing.assert_allclose(p[2], [1, 4, 3], atol=1e-12)


def test_channel_order_is_intrinsic_first_to_last():
    # R = Rz(90) @ Rx(90): Rx takes (0,1,0) to (0,0,1), which Rz leaves alone.
    zx = parse_bvh(chain("Zrotation Xrotation", "Zrotation", ["90 90 0"], child_offset="0 1 0"))
    np.testing.assert_allclose(zx.world_positions()[0, 1], [0, 0, 1], atol=1e-12)
    # R = Rx(90) @ Rz(90): Rz takes (0,1,0) to (-1,0,0), which Rx leaves alone.
    xz = parse_bvh(chain("Xrotation Zrotation", "Zrotation", ["90 90 0"], child_offset="0 1 0"))
    np.testing.assert_allclose(xz.world_positions()[0, 1], [-1, 0, 0], atol=1e-12)


def test_parent_rotation_carries_child_frame():
    # root Ry(90): x -> -z, so the child sits at (0,0,-1); child Rz(90) points its
    # end site's (1,0,0) along Ry(90) (0,1,0) = (0,1,0).
    b = parse_bvh(chain("Yrotation", "Zrotation", ["90 90"]))
    p = b.world_positions()[0]
    np.testing.assert_allclose(p[1], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(p[2], [0, 1, -1], atol=1e-12)


def test_position_channels_replace_the_offset_on_any_joint():
    b = parse_bvh(chain("Zrotation", "Yposition Zrotation Xposition", ["0 5 0 7", "90 5 0 7"], child_offset="1 2 3"))
    p = b.world_positions()
    np.testing.assert_allclose(p[0, 1], [7, 5, 3], atol=1e-12)  # x, y from channels, z from OFFSET
    np.testing.assert_allclose(p[1, 1], [-5, 7, 3], atol=1e-12)  # the same turned by Rz(90)


def _quat(axis: str, deg: np.ndarray) -> np.ndarray:
    half = np.deg2rad(deg) / 2
    q = np.zeros(deg.shape + (4,))
    q[..., 0] = np.cos(half)
    q[..., 1 + "XYZ".index(axis)] = np.sin(half)
    return q


def _qmul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def _qrot(q, v):
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], -1)
    conj = q * np.array([1, -1, -1, -1])
    return _qmul(_qmul(q, qv), conj)[..., 1:]


def test_random_angles_match_quaternion_composition():
    rng = np.random.default_rng(3)
    a = rng.uniform(-180, 180, size=(20, 6))
    t = rng.uniform(-2, 2, size=(20, 3))
    lines = [" ".join(f"{v:.6f}" for v in np.r_[t[i], a[i]]) for i in range(20)]
    text = chain("Xposition Yposition Zposition Yrotation Xrotation Zrotation", "Xrotation Zrotation Yrotation",
                 lines, child_offset="0.3 -0.7 0.2")
    p = parse_bvh(text).world_positions()
    a = np.array([[float(v) for v in ln.split()[3:]] for ln in lines])
    t = np.array([[float(v) for v in ln.split()[:3]] for ln in lines])
    q0 = _qmul(_qmul(_quat("Y", a[:, 0]), _quat("X", a[:, 1])), _quat("Z", a[:, 2]))
    q1 = _qmul(_qmul(_quat("X", a[:, 3]), _quat("Z", a[:, 4])), _quat("Y", a[:, 5]))
    child = t + _qrot(q0, np.broadcast_to([0.3, -0.7, 0.2], t.shape))
    end = child + _qrot(_qmul(q0, q1), np.broadcast_to([1.0, 0, 0], t.shape))
    np.testing.assert_allclose(p[:, 1], child, atol=1e-9)
    np.testing.assert_allclose(p[:, 2], end, atol=1e-9)


# ---------------------------------------------------------------- malformed input


@pytest.mark.parametrize(
    "edit, line, words",
    [
        (lambda s: s.replace("    CHANNELS 1 Zrotation", "    CHANNELS 1 Zrot"), 9, "channels of child"),
        (lambda s: s.replace("    OFFSET 1 0 0\n", "    OFFSET 1 zero 0\n", 1), 8, "number for the OFFSET of child"),
        (lambda s: s.replace("Frames: 2", "Frames: 3"), 17, "Frames: 3"),
        (lambda s: s.replace("\n90 0\n", "\n90 0 4\n"), 20, "expected 2 channel values"),
        (lambda s: s.replace("\n0 0\n", "\n0 x\n"), 19, "numbers"),
        (lambda s: s.replace("Frame Time: 0.04", "Frame Time: -1"), 18, "positive"),
        (lambda s: s.replace("  }\n}\n", "  }\n"), 15, "'MOTION' in joint root"),
        (lambda s: s.replace("End Site", "End Sight"), 10, "Site"),
        (lambda s: s.replace("MOTION", "MOTON"), 16, "MOTION"),
    ],
)
def test_malformed_files_name_file_and_line(edit, line, words):
    good = chain("Zrotation", "Zrotation", ["0 0", "90 0"])
    parse_bvh(good, "good.bvh")
    with pytest.raises(BvhError) as err:
        parse_bvh(edit(good), "bad.bvh")
    msg = str(err.value)
    assert msg.startswith(f"bad.bvh, line {line}:"), msg
    assert words in msg, msg
    assert isinstance(err.value, InputError)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(BvhError, match=re.escape(str(tmp_path / "nope.bvh"))):
        read_bvh(tmp_path / "nope.bvh")


# ---------------------------------------------------------------- real files


def _bones(bvh, skip=()):
    p = bvh.world_positions()
    idx = [j for j in range(1, len(bvh.names)) if j not in skip]
    return np.linalg.norm(p[:, idx] - p[:, bvh.parents[idx]], axis=-1), np.linalg.norm(bvh.offsets[idx], axis=-1)


def test_cmu_file_fps_and_constant_bones(shared):
    bvh = read_bvh(shared("motion", "cmu", "131_01.bvh"))
    assert bvh.fps == 120.0 and bvh.num_frames == 994 and len(bvh.names) == 38
    lengths, offsets = _bones(bvh)
    np.testing.assert_allclose(lengths, np.broadcast_to(offsets, lengths.shape), atol=1e-9)


def test_bandai_file_fps_and_constant_bones(shared):
    bvh = read_bvh(shared("motion", "bandai", "dataset-1_walk_normal_001.bvh"))
    assert bvh.fps == 30.0 and bvh.num_frames == 195
    # Hips' position channels carry the root motion: not a bone.
    lengths, offsets = _bones(bvh, skip=(bvh.index("Hips"),))
    np.testing.assert_allclose(lengths, np.broadcast_to(offsets, lengths.shape), atol=1e-6)
    hips_height = bvh.world_positions()[:, bvh.index("Hips"), 1]
    assert 80 < hips_height.min() and hips_height.max() < 100  # centimetres, Y up


# ---------------------------------------------------------------- retargeting


def test_detect_skeleton_lists_missing_names():
    b = parse_bvh(chain("Zrotation", "Zrotation", ["0 0"]), "tiny.bvh")
    with pytest.raises(InputError) as err:
        detect_skeleton(b)
    msg = str(err.value)
    assert msg.startswith("tiny.bvh:")
    for name in ("LeftElbow", "LeftForeArm", "LowerArm_L", "Toes_R"):
        assert name in msg


def test_up_rotations_are_proper_and_map_y_up():
    for up, v in {"+x": [1, 0, 0], "-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0],
                  "+z": [0, 0, 1], "-z": [0, 0, -1]}.items():
        r = up_rotation(up)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(r), 1.0)
        np.testing.assert_allclose(r @ [0, 1, 0], v, atol=1e-12)
    np.testing.assert_allclose(to_up(np.array([1.0, 2.0, 3.0]), "+z"), [1, -3, 2], atol=1e-12)
    with pytest.raises(InputError, match="up must be one of"):
        up_rotation("z")


def test_resample_halves_and_doubles():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(994, 15, 3))
    half = resample(x, 120.0, 60.0)
    assert half.shape == (497, 15, 3)
    np.testing.assert_allclose(half, x[::2], atol=1e-12)
    y = x[:195]
    double = resample(y, 30.0, 60.0)
    assert double.shape == (389, 15, 3)
    np.testing.assert_allclose(double[::2], y, atol=1e-12)
    np.testing.assert_allclose(double[1::2], 0.5 * (y[:-1] + y[1:]), atol=1e-12)
    quarter = resample(np.arange(10.0), 30.0, 25.0)  # times 0, 0.04, ...: source index 1.2 k
    np.testing.assert_allclose(quarter, 1.2 * np.arange(8), atol=1e-12)


def _facing_checks(joints, toes):
    """Median cosine between forward from the hips (left x up) and the toe direction."""
    up = np.array([0, 0, 1.0])
    fwd = np.cross(joints[:, J["l_hip"]] - joints[:, J["r_hip"]], up)
    feet = toes - joints[:, [J["l_ankle"], J["r_ankle"]]]
    feet = feet.mean(axis=1)
    feet -= (feet @ up)[:, None] * up
    cos = np.sum(fwd * feet, -1) / np.linalg.norm(fwd, axis=-1) / np.linalg.norm(feet, axis=-1)
    return float(np.median(cos))


@pytest.mark.parametrize(
    "folder, name, skeleton",
    [("cmu", "131_01.bvh", "cmu"), ("cmu", "131_02.bvh", "cmu"),
     ("bandai", "dataset-1_walk_normal_001.bvh", "bandai"), ("bandai", "dataset-1_bye_normal_001.bvh", "bandai")],
)
def test_retarget_units_axes_sides_head(shared, folder, name, skeleton):
    bvh = read_bvh(shared("motion", folder, name))
    sk = detect_skeleton(bvh)
    assert sk.name == skeleton
    joints_y, toes_y = retarget(bvh)
    joints, toes = to_up(joints_y, "+z"), to_up(toes_y, "+z")
    raw = bvh.world_positions() * (0.0254 / 0.45 if folder == "cmu" else 0.01)
    raw = to_up(raw, "+z")
    # metres: the leg (hip-knee-ankle) of an adult; stature from it 1.55-1.9 m
    leg = np.median(np.linalg.norm(joints[:, 9] - joints[:, 10], axis=-1) + np.linalg.norm(joints[:, 10] - joints[:, 11], axis=-1))
    assert 1.55 < leg / 0.491 < 1.9
    person = person_from_joints(joints, "p")
    assert 1.55 < person.height < 1.9
    # up: the head is above the pelvis along +z in every frame (131_01 leans
    # forward by about 45 degrees at one point), typically by 0.45-0.75 m
    rise = joints[:, J["head"], 2] - joints[:, J["pelvis"], 2]
    assert rise.min() > 0.3 and 0.45 < np.median(rise) < 0.75
    # the person's own left: forward = (l_hip - r_hip) x up agrees with the toes
    assert _facing_checks(joints, toes) > 0.8
    # direct joints are the BVH joints themselves
    for ours, theirs in sk.direct.items():
        np.testing.assert_allclose(joints[:, J[ours]], raw[:, bvh.index(theirs)], atol=1e-9)
    np.testing.assert_allclose(joints[:, 0], 0.5 * (raw[:, bvh.index(sk.direct["l_hip"])] + raw[:, bvh.index(sk.direct["r_hip"])]), atol=1e-9)
    # head centre above the BVH Head joint, by the documented distance along the neck
    head_joint = raw[:, bvh.index(sk.head)]
    neck = head_joint - raw[:, bvh.index(sk.neck)]
    neck /= np.linalg.norm(neck, axis=-1, keepdims=True)
    want = HEAD_CENTRE_FRACTION * HEAD_HEIGHT_RATIO * person.height
    np.testing.assert_allclose(joints[:, J["head"]], head_joint + want * neck, atol=1e-9)
    above = joints[:, J["head"], 2] - head_joint[:, 2]
    assert np.all(above > 0)  # (131_02 looks down much of the time: the neck tilts 43 degrees)


def test_walk_direction_agrees_with_facing(shared):
    for folder, name in (("cmu", "131_01.bvh"), ("bandai", "dataset-1_walk_normal_001.bvh")):
        joints, _ = retarget(read_bvh(shared("motion", folder, name)))
        joints = to_up(joints, "+z")
        move = joints[-1, 0] - joints[0, 0]
        fwd = np.cross(joints[:, J["l_hip"]] - joints[:, J["r_hip"]], [0, 0, 1.0]).mean(axis=0)
        move[2] = fwd[2] = 0
        assert move @ fwd / np.linalg.norm(move) / np.linalg.norm(fwd) > 0.9, name


def test_cgspeed_names_give_the_same_joints(shared):
    text = shared("motion", "cmu", "131_01.bvh").read_text()
    rename = {"LeftShoulder": "LeftArm", "RightShoulder": "RightArm", "LeftCollar": "LeftShoulder",
              "RightCollar": "RightShoulder", "LeftElbow": "LeftForeArm", "RightElbow": "RightForeArm",
              "LeftWrist": "LeftHand", "RightWrist": "RightHand", "LeftHip": "LeftUpLeg", "RightHip": "RightUpLeg",
              "LeftKnee": "LeftLeg", "RightKnee": "RightLeg", "LeftAnkle": "LeftFoot", "RightAnkle": "RightFoot",
              "LeftToe": "LeftToeBase", "RightToe": "RightToeBase", "Neck": "Neck1"}
    renamed = re.sub(r"\b(" + "|".join(rename) + r")\b", lambda m: rename[m.group(1)], text)
    a, _ = retarget(parse_bvh(text, "cmu"))
    b_bvh = parse_bvh(renamed, "cgspeed")
    assert detect_skeleton(b_bvh) is SKELETONS["cgspeed"]
    b, _ = retarget(b_bvh)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_place_and_person_lengths():
    rng = np.random.default_rng(1)
    joints = rng.normal(size=(30, 15, 3)) * 0.3 + [5.0, -2.0, 1.0]
    placed = place(joints, "+z", floor_point=(1.0, 2.0, 0.5), ankle=0.07)
    np.testing.assert_allclose(placed[0, 0, :2], [1.0, 2.0], atol=1e-12)
    assert np.isclose(placed[:, [11, 14], 2].min(), 0.57)
    np.testing.assert_allclose(np.diff(placed - joints, axis=0), 0, atol=1e-12)  # a pure translation
    person = person_from_joints(joints, "bob")
    assert person.id == "bob"
    d = lambda a, b: np.median(np.linalg.norm(joints[:, a] - joints[:, b], axis=1))  # noqa: E731
    assert np.isclose(person.lengths["forearm"], (d(4, 5) + d(7, 8)) / 2)
    assert np.isclose(person.lengths["neck_head"], d(1, 2))
    assert np.isclose(person.lengths["hip_width"], d(9, 12))
    assert np.isclose(person.height, (person.lengths["thigh"] + person.lengths["shin"]) / LEG_RATIO)
