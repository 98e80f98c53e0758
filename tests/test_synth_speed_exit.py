"""synth --speed (time-scaled BVH playback) and --motion exit (out of every view and back).

--speed: the test writes its own BVH whose joints hang rigidly off the root, so the truth
of any playback is the root channels interpolated in time with numpy (``np.interp`` over
the source frames), turned from Y up to Z up. --motion exit: frames the truth marks absent
have no pixel of the person in any camera's mask (read back with OpenCV) and every joint
beyond the backdrop's 5 m radius; every other frame shows the person.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from motion_helpers import SOURCE_FPS, write_tiny_bvh
from stratapose.cli import main

JOINTS = ["pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
          "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"]


def _truth(scene):
    return [json.loads(line) for line in (scene / "groundtruth.jsonl").read_text().splitlines() if line.strip()]


def _synth(folder, *args):
    assert main(["synth", str(folder), "--no-progress", "--cameras", "1", "--size", "64x48", *args]) == 0
    return folder


@pytest.mark.parametrize("speed", [1.5, 0.7])
def test_speed_plays_the_take_faster_by_linear_interpolation_of_the_source(tmp_path, speed):
    bvh = write_tiny_bvh(tmp_path / "tiny.bvh", frames=240)
    frames, fps = 12, 25.0
    scene = _synth(tmp_path / "scene", "--motion", str(bvh), "--num-frames", str(frames), "--speed", str(speed))
    truth = np.array([[obj["people"]["alice"]["joints"][j] for j in JOINTS] for obj in _truth(scene)])
    # independent: the root's source samples, interpolated at source time speed * k / fps
    src_t = np.arange(240) / SOURCE_FPS
    text = bvh.read_text().split("MOTION")[1].splitlines()[3:]
    root = np.array([[float(v) for v in line.split()[:3]] for line in text if line.strip()]) * 0.01  # cm -> m
    t = speed * np.arange(frames) / fps
    moved = np.stack([np.interp(t, src_t, root[:, a]) for a in range(3)], -1)
    moved = np.stack([moved[:, 0], -moved[:, 2], moved[:, 1]], -1)  # Y up -> Z up: (x, y, z) -> (x, -z, y)
    expected = moved - moved[0]
    for j in range(len(JOINTS)):  # every joint moves with the root (the placement is one translation)
        np.testing.assert_allclose(truth[:, j] - truth[0, j], expected, atol=1e-9)
    # and the faster take really covers more of the source: not the unscaled playback
    plain = np.stack([np.interp(np.arange(frames) / fps, src_t, root[:, a]) for a in range(3)], -1)
    assert np.abs((plain[:, 0] - plain[0, 0]) - expected[:, 0]).max() > 0.01


def test_speed_errors_name_the_flag(tmp_path, capsys):
    bvh = write_tiny_bvh(tmp_path / "tiny.bvh", frames=60)
    assert main(["synth", str(tmp_path / "a"), "--motion", str(bvh), "--speed", "0", "--no-progress"]) == 2
    assert "--speed must be a positive number" in capsys.readouterr().err
    assert main(["synth", str(tmp_path / "b"), "--motion", "walk", "--speed", "1.5", "--no-progress"]) == 2
    assert "--speed applies to BVH takes" in capsys.readouterr().err
    # 60 source frames (0.49 s) played 3x faster hold 37 frames at 25 fps, not 50
    assert main(["synth", str(tmp_path / "c"), "--motion", str(bvh), "--speed", "3", "--num-frames", "50",
                 "--no-progress"]) == 2
    assert "played at 3x" in capsys.readouterr().err


def test_exit_take_leaves_every_view_and_comes_back(tmp_path):
    scene = tmp_path / "exit"
    assert main(["synth", str(scene), "--motion", "exit", "--fps", "10", "--num-frames", "91", "--cameras", "3", "--size", "48x36",
                 "--no-progress"]) == 0
    truth = _truth(scene)
    absent = np.array(["absent" in obj["people"]["alice"] for obj in truth])
    assert not absent[0] and not absent[-1]
    k = np.flatnonzero(absent)
    assert k.size >= 8 and np.all(np.diff(k) == 1), "one contiguous absent stretch in the middle"
    cams = sorted(p.name for p in (scene / "masks").iterdir())
    assert len(cams) == 3
    for f, obj in enumerate(truth):
        entry = obj["people"]["alice"]
        pixels = sum(int(np.count_nonzero(cv2.imread(str(scene / "masks" / c / f"{f:06d}.png"),
                                                     cv2.IMREAD_UNCHANGED) == 1)) for c in cams)
        if absent[f]:
            assert entry == {"absent": True}
            assert pixels == 0, f"frame {f}: marked absent but {pixels} mask pixels show the person"
        else:
            assert pixels > 0, f"frame {f}: present in the truth but no camera shows the person"
            xy = np.array([entry["joints"][j][:2] for j in JOINTS])
            if f in (k[0] - 1, k[-1] + 1):
                assert np.hypot(*xy.T).max() > 4.5  # at the backdrop just before leaving / after coming back
    # before and after the absent stretch, the person is at the studio centre
    first = np.array(truth[0]["people"]["alice"]["joints"]["pelvis"][:2])
    last = np.array(truth[-1]["people"]["alice"]["joints"]["pelvis"][:2])
    assert np.hypot(*first) < 0.5 and np.hypot(*last) < 0.5
    # the absent frames' truth lines still read as truth (evaluate skips them)
    from stratapose.scene.frame_objects import read_frame_objects

    assert len(read_frame_objects(scene / "groundtruth.jsonl", ["alice"])) == 91


def test_exit_refuses_a_take_too_short_to_walk_out_and_back(tmp_path, capsys):
    assert main(["synth", str(tmp_path / "x"), "--motion", "exit", "--num-frames", "100", "--no-progress"]) == 2
    assert "--num-frames must be 226 to 376" in capsys.readouterr().err


def test_start_frame_plays_the_take_from_there_placed_anew(tmp_path, capsys):
    bvh = write_tiny_bvh(tmp_path / "tiny.bvh", frames=240)
    full = _synth(tmp_path / "full", "--motion", str(bvh), "--num-frames", "30")
    part = _synth(tmp_path / "part", "--motion", str(bvh), "--num-frames", "12", "--start-frame", "9")
    a = np.array([[obj["people"]["alice"]["joints"][j] for j in JOINTS] for obj in _truth(full)])
    b = np.array([[obj["people"]["alice"]["joints"][j] for j in JOINTS] for obj in _truth(part)])
    assert b.shape == (12, len(JOINTS), 3)
    # the same motion as the full take's frames 9..20, moved by one horizontal offset (placed anew)
    shift = (b - a[9:21]).reshape(-1, 3)
    np.testing.assert_allclose(shift, np.broadcast_to(shift[0], shift.shape), atol=1e-9)
    assert abs(shift[0, 2]) < 1e-9 and np.linalg.norm(shift[0, :2]) > 1e-3
    # its pelvis path is centred, as a take's is
    lo, hi = b[:, 0, :2].min(0), b[:, 0, :2].max(0)
    np.testing.assert_allclose(0.5 * (lo + hi), 0.0, atol=1e-9)
    capsys.readouterr()
    assert main(["synth", str(tmp_path / "x"), "--motion", str(bvh), "--start-frame", "-1", "--no-progress"]) == 2
    assert "--start-frame must be a non-negative" in capsys.readouterr().err
    assert main(["synth", str(tmp_path / "y"), "--motion", "walk", "--start-frame", "2", "--no-progress"]) == 2
    assert "--start-frame applies to BVH takes" in capsys.readouterr().err
    # 240 source frames at 120 fps hold 50 frames at 25 fps: 45 from frame 10 are too many
    assert main(["synth", str(tmp_path / "z"), "--motion", str(bvh), "--start-frame", "10", "--num-frames", "45",
                 "--no-progress"]) == 2
    assert "from --start-frame 10" in capsys.readouterr().err
