"""`stratapose render`: videos read back with OpenCV, overlays checked against joints projected
with cv2.projectPoints from the scene's calibration (independently of the drawing code)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from take_helpers import (COLOURS, PARTS, near_colour, poses_line, project_cv, read_cameras, read_truth, read_video,
                          synth_scene, write_poses)

pytest.importorskip("av", reason="the video extra (PyAV) is not installed")

FRAMES = 6
ABSENT = (3, "bob")        # bob is reported absent at frame 3
FLAGGED = {2: ["l_arm"], 3: ["l_arm", "r_leg"]}   # alice's flagged parts


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    """A tiny take: 2 people, 6 frames, 3 cameras at 320x240, and poses.jsonl from the truth."""
    from stratapose.body.models.paper22 import Paper22
    from stratapose.scene.load import load_scene

    root = tmp_path_factory.mktemp("render")
    scene = synth_scene(root / "scene", people=2, frames=FRAMES, cameras=3)
    loaded = load_scene(scene)
    bodies = {p.id: Paper22(p.person) for p in loaded.people}
    rng = np.random.default_rng(5)
    truth = read_truth(scene)
    lines, joints = [], {}
    for f in range(FRAMES):
        people = {}
        for pid, body in bodies.items():
            if (f, pid) == ABSENT:
                people[pid] = {"absent": True}
                continue
            params = body.params_from_joints(truth[f][pid][None])[0]
            j = body.joints(params[None])[0]
            joints[(f, pid)] = j
            people[pid] = {"joints": j, "params": params, "confidence": rng.uniform(0.2, 0.6, 5),
                           "lost": FLAGGED.get(f, []) if pid == "alice" else []}
        lines.append(poses_line(f, people))
    out = write_poses(root / "out", lines)
    return {"scene": scene, "out": out, "joints": joints, "cameras": read_cameras(scene), "root": root}


def raw_frame(scene: Path, camera: str, frame: int) -> np.ndarray:
    return cv2.imread(str(scene / "images" / camera / f"{frame:06d}.jpg"))


@pytest.fixture(scope="module")
def videos(take):
    """One video per camera of the take (written once for the tests below)."""
    target = take["root"] / "videos" / "{camera}.mp4"
    assert main(["render", str(take["out"]), str(take["scene"]), "-o", str(target), "--no-progress"]) == 0
    return {name: take["root"] / "videos" / f"{name}.mp4" for name in take["cameras"]}


def test_per_camera_videos_draw_the_tracked_joints(take, videos):
    scene, cams = take["scene"], take["cameras"]
    for name, cam in cams.items():
        path = videos[name]
        cap = cv2.VideoCapture(str(path))
        assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == FRAMES
        fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode()
        cap.release()
        assert fourcc.lower() in ("avc1", "h264")
        frames = read_video(path)
        assert len(frames) == FRAMES
        for f, img in enumerate(frames):
            assert img.shape == (cam["size"][1], cam["size"][0], 3)
            raw = raw_frame(scene, name, f)
            for k, pid in enumerate(("alice", "bob")):
                if (f, pid) == ABSENT:
                    continue
                uv = project_cv(cam, take["joints"][(f, pid)])
                inside = (uv >= 8).all(axis=1) & (uv[:, 0] < cam["size"][0] - 8) & (uv[:, 1] < cam["size"][1] - 8)
                assert inside.sum() >= 10
                # the person's colour at (almost) every projected joint, where the footage is not that colour
                hit = near_colour(img, uv[inside], COLOURS[k], radius=2, tol=70)
                raw_hit = near_colour(raw, uv[inside], COLOURS[k], radius=2, tol=70)
                assert hit.mean() >= 0.9, (name, f, pid, hit)
                assert raw_hit.mean() <= 0.2
                diff = [np.abs(img[v - 1:v + 2, u - 1:u + 2].astype(int) - raw[v - 1:v + 2, u - 1:u + 2]).max()
                        for u, v in np.rint(uv[inside]).astype(int)]
                assert np.mean(np.array(diff) > 60) >= 0.9


def _red(img: np.ndarray) -> np.ndarray:
    """Pixels where red dominates (the flagged colour after 4:2:0 compression over a blue screen)."""
    b, g, r = (img[..., i].astype(int) for i in range(3))
    return (r > 150) & (r - g > 80) & (r - b > 40)


def test_absent_person_not_drawn_and_flagged_parts_red(take, videos):
    cams, j = take["cameras"], take["joints"]
    frames = {name: read_video(videos[name]) for name in cams}
    f, pid = ABSENT
    for name, cam in cams.items():
        # where bob stood in frames 2 and 4, his colour is there; at frame 3 it is not
        box_uv = np.concatenate([project_cv(cam, j[(g, pid)]) for g in (f - 1, f + 1)])
        x0, y0 = np.floor(box_uv.min(axis=0)).astype(int) - 3
        x1, y1 = np.ceil(box_uv.max(axis=0)).astype(int) + 4

        def yellow(img):
            patch = img[max(0, y0):y1, max(0, x0):x1].astype(float)
            return int((np.linalg.norm(patch - COLOURS[1], axis=-1) < 70).sum())

        assert yellow(frames[name][f - 1]) > 30 and yellow(frames[name][f + 1]) > 30
        assert yellow(frames[name][f]) == 0

    # alice's flagged left arm (frames 2-3): red around her left elbow and wrist, none in frames 0-1
    def red_near_arm(g):
        total = 0
        for name, cam in cams.items():
            uv = project_cv(cam, j[(g, "alice")][[4, 5]])
            x0, y0 = np.floor(uv.min(axis=0)).astype(int) - 8
            x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 9
            total += int(_red(frames[name][g])[max(0, y0):y1, max(0, x0):x1].sum())
        return total

    assert red_near_arm(2) > 40 and red_near_arm(3) > 40
    assert red_near_arm(0) == 0 and red_near_arm(1) == 0


def test_mosaic_size_frames_and_cameras(take):
    scene, out = take["scene"], take["out"]
    path = take["root"] / "mosaic.mp4"
    assert main(["render", str(out), str(scene), "-o", str(path), "--mosaic", "--size", "480x200",
                 "--frames", "1:4", "--no-progress"]) == 0
    frames = read_video(path)
    assert len(frames) == 4 and frames[0].shape == (200, 480, 3)
    for k, colour in enumerate(COLOURS):   # both people drawn
        assert (np.linalg.norm(frames[0].astype(float) - colour, axis=-1) < 60).sum() > 50
    # default mosaic of two chosen cameras: tiles at the cameras' size, side by side
    path2 = take["root"] / "mosaic2.mkv"
    assert main(["render", str(out), str(scene), "-o", str(path2), "--mosaic", "--cameras", "cam02,cam00",
                 "--no-progress"]) == 0
    frames = read_video(path2)
    assert len(frames) == FRAMES
    h, w = frames[0].shape[:2]
    assert w >= 2 * 320 and 240 <= h < 2 * 240


def test_crop_fills_the_picture(take, tmp_path):
    scene = take["scene"]
    # alice alone (bob in no line): the crop follows her
    lines = [json.loads(x) for x in (take["out"] / "poses.jsonl").read_text().splitlines()]
    for obj in lines:
        del obj["people"]["bob"]
    out = write_poses(tmp_path / "alice", [json.dumps(o) + "\n" for o in lines])
    full, crop = tmp_path / "full.mp4", tmp_path / "crop.mp4"
    args = [str(out), str(scene), "--cameras", "cam00", "--no-progress"]
    assert main(["render", *args, "-o", str(full)]) == 0
    assert main(["render", *args, "-o", str(crop), "--crop", "--size", "240x320"]) == 0
    a, b = read_video(full), read_video(crop)
    assert len(b) == FRAMES and b[0].shape == (320, 240, 3)

    def extent(img):
        """Height of the box of alice's colour, as a fraction of the picture (below the text lines
        at the top, which name her in her colour too)."""
        mask = np.linalg.norm(img.astype(float) - COLOURS[0], axis=-1) < 60
        mask[:40] = False
        ys = np.flatnonzero(mask.any(axis=1))
        return (ys.max() - ys.min()) / img.shape[0]

    cropped, whole = np.mean([extent(x) for x in b]), np.mean([extent(x) for x in a])
    assert cropped > 0.5 and cropped > 1.3 * whole     # she fills over half the picture's height


def test_tracked_run(take, tmp_path):
    """A real tracker run (its run.json names the body model) renders as well."""
    scene = take["scene"]
    out = tmp_path / "tracked"
    assert main(["track", str(scene), "-o", str(out), "--particles", "40", "--no-progress"]) == 0
    path = tmp_path / "t.mp4"
    assert main(["render", str(out), str(scene), "-o", str(path), "--cameras", "cam00", "--no-progress"]) == 0
    assert len(read_video(path)) == FRAMES


@pytest.mark.parametrize("argv, message", [
    (["{missing}", "{scene}", "-o", "{tmp}/x.mp4"], "the tracker output folder does not exist"),
    (["{empty}", "{scene}", "-o", "{tmp}/x.mp4"], "poses.jsonl: missing"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--cameras", "cam07"], "'cam07' is not a camera"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--mosaic", "--size", "640by480"], "--size must be WxH"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--mosaic", "--size", "641x480"], "must be even"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--mosaic", "--frames", "3"], "--frames must be A:B"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--mosaic", "--frames", "4:2"], "before the first"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4", "--mosaic", "--frames", "100:200"], "no scene frame in 100..200"),
    (["{out}", "{scene}", "-o", "{tmp}/x.mp4"], "put {camera} in the file name"),
    (["{out}", "{scene}", "-o", "{tmp}/{camera}.mp4", "--mosaic"], "remove {camera}"),
    (["{out}", "{scene}", "-o", "{tmp}/x.gif", "--mosaic"], "a video is written as .mp4"),
])
def test_bad_inputs_exit_2(take, tmp_path, capsys, argv, message):
    (tmp_path / "empty").mkdir()
    subs = {"{missing}": str(tmp_path / "nope"), "{empty}": str(tmp_path / "empty"), "{scene}": str(take["scene"]),
            "{out}": str(take["out"]), "{tmp}": str(tmp_path)}
    args = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        args.append(a)
    assert main(["render", *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stratapose render: error:") and message in err, err
    assert "Traceback" not in err
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*part*"))


def test_without_pyav_exit_2_names_the_extra(take, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "av", None)      # import av raises ImportError
    path = tmp_path / "x.mp4"
    assert main(["render", str(take["out"]), str(take["scene"]), "-o", str(path), "--mosaic", "--no-progress"]) == 2
    assert 'pip install "stratapose[video]"' in capsys.readouterr().err
    assert not path.exists()
    from stratapose.commands.demo import _overlay_video

    note = _overlay_video(None, take["out"], path, False)
    assert "skipped" in note and "stratapose[video]" in note and not path.exists()


def test_failed_render_keeps_the_earlier_video(take, tmp_path, capsys):
    scene = tmp_path / "scene"
    shutil.copytree(take["scene"], scene)
    path = tmp_path / "v.mp4"
    args = ["render", str(take["out"]), str(scene), "-o", str(path), "--mosaic", "--no-progress"]
    assert main(args) == 0
    before = path.read_bytes()
    (scene / "images" / "cam01" / "000004.jpg").write_bytes(b"not a jpeg")
    assert main(args) == 2
    assert "000004.jpg" in capsys.readouterr().err
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if p.is_file()] == ["v.mp4"]


def test_poses_errors_name_the_line(take, tmp_path, capsys):
    lines = (take["out"] / "poses.jsonl").read_text().splitlines(keepends=True)
    bad = json.loads(lines[2])
    bad["people"]["alice"]["lost"] = ["tail"]
    out = write_poses(tmp_path / "bad", lines[:2] + [json.dumps(bad) + "\n"] + lines[3:])
    assert main(["render", str(out), str(take["scene"]), "-o", str(tmp_path / "x.mp4"), "--mosaic",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "poses.jsonl: line 3: people.alice.lost" in err and str(PARTS) in err


def test_crop_windows_contain_the_boxes_and_are_smooth():
    """Property check on jittery boxes: every frame's box lies inside its window, and the window
    moves much more smoothly than the boxes do."""
    from stratapose.render.views import crop_windows

    rng = np.random.default_rng(3)
    F, aspect = 120, 0.75
    t = np.arange(F)
    cu = 300 + 2.0 * t + rng.normal(0, 6, F)          # walking right with jitter
    cv = 240 + rng.normal(0, 4, F)
    bw, bh = 80 + rng.normal(0, 5, F), 200 + rng.normal(0, 8, F)
    boxes = np.stack([cu - bw / 2, cv - bh / 2, cu + bw / 2, cv + bh / 2], axis=1)
    boxes[40:45] = np.nan                              # nobody seen for a few frames
    win = crop_windows(boxes, (640, 480), aspect, fps=25.0)
    assert win.shape == (F, 3) and np.isfinite(win).all()
    ok = np.isfinite(boxes).all(axis=1)
    half_h, half_w = win[:, 2] / 2, win[:, 2] * aspect / 2
    assert (boxes[ok, 0] >= win[ok, 0] - half_w[ok] - 1e-9).all() and (boxes[ok, 2] <= win[ok, 0] + half_w[ok] + 1e-9).all()
    assert (boxes[ok, 1] >= win[ok, 1] - half_h[ok] - 1e-9).all() and (boxes[ok, 3] <= win[ok, 1] + half_h[ok] + 1e-9).all()

    def accel(x):
        return np.sqrt(np.mean(np.diff(x[np.isfinite(x)], 2) ** 2))

    assert accel(win[:, 0]) < accel(cu[ok]) / 5 and accel(win[:, 1]) < accel(cv[ok]) / 5
    # a single picture: the window is the box's own, no smoothing
    one = crop_windows(boxes[:1], (640, 480), aspect, fps=25.0, smooth=False)
    assert np.allclose(one[0, :2], [cu[0], cv[0]])
    assert crop_windows(np.full((3, 4), np.nan), (640, 480), aspect, 25.0) is None


def test_codec_fallback_warns(take, tmp_path, capsys, monkeypatch):
    """An FFmpeg build without H.264: MPEG-4 part 2 with a warning, still readable."""
    import stratapose.render.take as take_module

    monkeypatch.setattr(take_module, "pick_codec", lambda av: ("mpeg4", False))
    path = tmp_path / "m.mp4"
    assert main(["render", str(take["out"]), str(take["scene"]), "-o", str(path), "--cameras", "cam02",
                 "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "no H.264 encoder" in captured.err and "mpeg4" in captured.out
    frames = read_video(path)
    assert len(frames) == FRAMES and frames[0].shape == (240, 320, 3)
