"""Real recordings: [files] / [masks] patterns, single-frame scenes, [sync], gaps, no init.json,
`stratapose scene new` (synthetic folders and the real layouts of the shared data)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from stratapose.errors import InputError, SceneError
from stratapose.scene.load import load_scene
from stratapose.scene.patterns import fill_pattern
from stratapose.scene.reader import FrameReader

from scene_helpers import SIZE, build_scene, init_object, write_calibration  # noqa: E402


W, H = SIZE


def image(seed: int, shape=(H, W, 3)) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)


def recording(root: Path, names, frames, name_of, ext=".png") -> dict:
    """Frames written outside any images/ folder, named by ``name_of(cam_index, name, frame)``."""
    written = {}
    for i, cam in enumerate(names):
        for f in frames:
            path = root / name_of(i, cam, f)
            path.parent.mkdir(parents=True, exist_ok=True)
            written[cam, f] = image(100 * i + f)
            assert cv2.imwrite(str(path), written[cam, f])
    return written


def scene_toml(folder: Path, body: str, people=("alice",), init: int | None = 0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "people").mkdir(exist_ok=True)
    for pid in people:
        (folder / "people" / f"{pid}.toml").write_text(f'format_version = 1\nid = "{pid}"\nheight = 1.7\n')
    if init is not None:
        (folder / "init.json").write_text(json.dumps(init_object(init, people)))
    people_toml = "".join(f'\n[[people]]\nid = "{p}"\nmodel = "people/{p}.toml"\n' for p in people)
    (folder / "scene.toml").write_text('format_version = 1\nfps = 25.0\nup = "+z"\n'
                                       f'calibration = "calibration.toml"\n{body}\n{people_toml}')
    return folder


def problems_of(folder: Path) -> list[str]:
    with pytest.raises(SceneError) as info:
        load_scene(folder)
    return info.value.problems


@pytest.mark.parametrize("pattern, name_of", [
    ("rec/CAM{index1}/image{frame:04d}.bmp", lambda i, c, f: f"rec/CAM{i + 1}/image{f:04d}.bmp"),
    ("rec/{index}_{camera}_{frame}.tif", lambda i, c, f: f"rec/{i}_{c}_{f}.tif"),
    ("rec/v{index1:02d}/{frame:03d}/x.png", lambda i, c, f: f"rec/v{i + 1:02d}/{f:03d}/x.png"),
    ("rec/{camera}-{frame:02d}.JPG", lambda i, c, f: f"rec/{c}-{f:02d}.JPG"),
])
def test_patterns_each_placeholder(tmp_path, pattern, name_of):
    folder = tmp_path / "s"
    names = ("left", "right")
    written = recording(folder, names, [4, 5, 6], name_of, ext="")
    write_calibration(folder / "calibration.toml", names)
    scene_toml(folder, f'[files]\n"*" = "{pattern}"', init=4)
    scene = load_scene(folder)
    assert scene.frames == range(4, 7)
    with FrameReader(scene) as reader:
        for f in (4, 6):
            for cam, img in zip(names, reader.read(f)):
                if pattern.endswith((".bmp", ".tif", ".png")):
                    np.testing.assert_array_equal(img, written[cam, f])  # lossless round trip
                else:
                    assert img.shape == (H, W, 3)


def test_camera_key_overrides_star_and_unknown_keys(tmp_path):
    folder = tmp_path / "s"
    recording(folder, ("a", "b"), [0, 1], lambda i, c, f: f"r/{c}/{f}.png")
    recording(folder, ("b",), [0, 1], lambda i, c, f: f"other/{f:05d}.png")
    write_calibration(folder / "calibration.toml", ("a", "b"))
    scene_toml(folder, '[files]\n"*" = "r/{camera}/{frame}.png"\nb = "other/{frame:05d}.png"')
    scene = load_scene(folder)
    assert scene.sources["b"].files[1] == folder / "other" / "00001.png"
    toml = folder / "scene.toml"
    scene_toml(folder, '[files]\n"*" = "r/{cam}/{frame:6d}.png"\nz = "x"')
    ps = problems_of(folder)
    assert any(p.startswith(f'{toml}: files."*": {{cam}}: unknown placeholder') for p in ps), ps
    assert any(p.startswith(f"{toml}: files.z: 'z' is not a camera") for p in ps), ps
    scene_toml(folder, '[files]\n"*" = "r/{camera}/{frame:6d}.png"')
    (p, _) = problems_of(folder)
    assert p.startswith(f'{toml}: files."*": {{frame:6d}}') and "0<width>d" in p
    scene_toml(folder, '[files]\n"*" = "r/{camera}/x{frame}.png"')
    (p, _) = problems_of(folder)
    assert p.startswith(f'{toml}: files."*": no file matches {folder}/r/a/x{{frame}}.png for camera a')


def test_fill_pattern_specs():
    pieces, problems = fill_pattern("C{index1:02d}/{camera:>4}/{index}{{x}}/{frame:04d}.png", "ab", 2)
    assert not problems
    text = "".join(p if isinstance(p, str) else f"<{p[1]}>" for p in pieces)
    assert text == "C03/  ab/2{x}/<4>.png"
    _, problems = fill_pattern("{camera!r}/{0}/{frame:x}", "a", 0)
    assert len(problems) == 3


def test_single_frame_scene(tmp_path):
    folder = tmp_path / "s"
    written = recording(folder, ("c0", "c1"), [0], lambda i, c, f: f"shots/{c}.png")
    write_calibration(folder / "calibration.toml", ("c0", "c1"))
    scene_toml(folder, '[files]\n"*" = "shots/{camera}.png"', init=None)
    scene = load_scene(folder)
    assert scene.frames == range(0, 1) and scene.init is None and scene.init_frame == 0
    with FrameReader(scene) as reader:
        np.testing.assert_array_equal(reader.read(0)[1], written["c1", 0])


def test_images_folder_bmp_tif_any_case(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("a", "b"), frames=range(2), ext=".BMP")
    for f in range(2):
        (folder / "images" / "b" / f"{f:06d}.BMP").unlink()
        cv2.imwrite(str(folder / "images" / "b" / f"{f:06d}.tiff"), image(f))
    scene = load_scene(folder)
    with FrameReader(scene) as reader:
        np.testing.assert_array_equal(reader.read(1)[1], image(1))


def test_masks_table_labels_and_0_255(tmp_path):
    folder = tmp_path / "s"
    recording(folder, ("a", "b"), [0, 1], lambda i, c, f: f"CAM{i + 1}/image{f:04d}.bmp")
    labels = np.zeros((H, W), np.uint8)
    labels[2:8, 2:8], labels[10:20, 10:20], labels[0, 0] = 1, 2, 7
    fg = np.where(labels > 0, 255, 0).astype(np.uint8)
    for f in (0, 1):
        (folder / "FG1").mkdir(exist_ok=True)
        (folder / "lab").mkdir(exist_ok=True)
        cv2.imwrite(str(folder / "FG1" / f"image{f:04d}.bmp"), np.dstack([fg] * 3))  # colour: read as grey
        cv2.imwrite(str(folder / "lab" / f"{f:06d}.png"), labels)
    write_calibration(folder / "calibration.toml", ("a", "b"))
    scene_toml(folder, '[files]\n"*" = "CAM{index1}/image{frame:04d}.bmp"\n'
                       '[masks]\na = "FG{index1}/image{frame:04d}.bmp"\nb = "lab"', people=("p", "q"))
    scene = load_scene(folder)
    assert scene.segmentation.method == "masks"  # default when [masks] is given
    with FrameReader(scene) as reader:
        ma, mb = reader.read_masks(1)
    np.testing.assert_array_equal(ma, fg)  # 255: a person, unlabelled
    expected = labels.copy()
    expected[0, 0] = 255  # 7 > P = 2: a person, unlabelled
    np.testing.assert_array_equal(mb, expected)
    # a missing mask names the key and the pattern
    (folder / "FG1" / "image0001.bmp").unlink()
    (p,) = problems_of(folder)
    assert p.startswith(f'{folder / "scene.toml"}: masks.a: {folder}/FG1/image{{frame:04d}}.bmp') and " 1 " in p
    # a camera without a [masks] entry, and videos are not masks
    scene_toml(folder, '[files]\n"*" = "CAM{index1}/image{frame:04d}.bmp"\n[masks]\nb = "lab"')
    (p,) = problems_of(folder)
    assert "masks: no entry for camera a" in p


def test_sync_offsets(tmp_path):
    folder = tmp_path / "s"
    recording(folder, ("a",), range(0, 5), lambda i, c, f: f"r/{c}/{f}.png")
    recording(folder, ("b",), range(0, 5), lambda i, c, f: f"r/{c}/{f}.png")
    write_calibration(folder / "calibration.toml", ("a", "b"))
    # b = 2: scene frame k is b's file k + 2 (b started 2 frames before a)
    scene_toml(folder, '[files]\n"*" = "r/{camera}/{frame}.png"\n[sync]\nb = 2')
    scene = load_scene(folder)
    assert scene.frames == range(0, 3)
    with FrameReader(scene) as reader:
        a, b = reader.read(1)
    np.testing.assert_array_equal(a, image(1))
    np.testing.assert_array_equal(b, image(3))  # b's file 3
    # a = -1: a started late, its file 0 is scene frame 1
    scene_toml(folder, '[files]\n"*" = "r/{camera}/{frame}.png"\n[sync]\na = -1', init=1)
    assert load_scene(folder).frames == range(1, 5)
    scene_toml(folder, '[files]\n"*" = "r/{camera}/{frame}.png"\n[sync]\na = 1.5\nzz = 1')
    ps = problems_of(folder)
    toml = folder / "scene.toml"
    assert any(p.startswith(f"{toml}: sync.a: expected a whole number") for p in ps)
    assert any(p.startswith(f"{toml}: sync.zz:") for p in ps)


def test_gaps_accepted_by_validate_refused_by_track(tmp_path, capsys):
    folder = build_scene(tmp_path / "s", frames=range(5))
    for cam in ("cam0", "cam1"):
        (folder / "images" / cam / "000002.png").unlink()
    (folder / "images" / "cam1" / "000003.png").unlink()
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "0-1, 4" in out and "not contiguous" in out
    assert main(["show", str(folder), "--frame", "4", "-o", str(tmp_path / "sheet.png")]) == 0
    assert main(["track", str(folder), "-o", str(tmp_path / "out"), "--no-progress", "--particles", "8"]) == 2
    err = capsys.readouterr().err
    assert "frame 2 is missing" in err and "contiguous" in err and str(folder / "scene.toml") in err
    import stratapose

    with pytest.raises(InputError, match="frame 2 is missing"):
        stratapose.Tracker(folder)


def test_no_init_json_validate_show_ok_track_exit_2(tmp_path, capsys):
    folder = build_scene(tmp_path / "s", frames=range(2))
    (folder / "init.json").unlink()
    assert main(["validate", str(folder)]) == 0
    assert "no init.json" in capsys.readouterr().out
    assert main(["show", str(folder), "-o", str(tmp_path / "sheet.png")]) == 0
    assert "no skeleton drawn" in capsys.readouterr().err
    assert main(["track", str(folder), "-o", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(folder / "init.json") in err and "missing" in err and "stratapose init" in err


def test_scene_new_on_synth(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["synth", "rec", "--num-frames", "3", "--cameras", "3"]) == 0
    capsys.readouterr()
    args = ["scene", "new", "take", "--calibration", "rec/calibration.toml",
            "--frames", "rec/images/{camera}/{frame:06d}.jpg", "--masks", "rec/masks/{camera}/{frame:06d}.png",
            "--person", "alice", "--height", "1.68", "--fps", "25"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "3 frames found" in out and "alice (1.68 m)" in out and "stratapose track take" in out
    text = (tmp_path / "take" / "scene.toml").read_text()
    assert '"*" = "../rec/images/{camera}/{frame:06d}.jpg"' in text and not (tmp_path / "take" / "init.json").exists()
    assert not (tmp_path / "take" / "images").exists()  # nothing copied
    scene = load_scene(tmp_path / "take")
    assert scene.segmentation.method == "masks" and scene.person("alice").height == 1.68
    assert main(args) == 2 and "--force" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: --people and --person exclude each other
        main(args + ["--force", "--people", "2"])
    capsys.readouterr()
    assert main(args[:4] + ["rec/nope.toml"] + args[5:] + ["--force"]) == 2
    assert "--calibration rec/nope.toml" in capsys.readouterr().err
    assert main(["scene", "new", "t2", "--calibration", "rec/calibration.toml", "--frames", "rec/x/{frame}.png",
                 "--people", "2", "--height", "1.7", "1.8", "1.9"]) == 2
    assert "--height" in capsys.readouterr().err


# --- the layouts of real recordings (shared data; read-only, nothing written there) ---

def _new(tmp_path: Path, *args: str) -> tuple[int, str]:
    code = main(["scene", "new", str(tmp_path / "scene"), *args])
    return code


def test_scene_new_surrey(tmp_path, shared, capsys):
    root = shared("real", "surrey-bluescreen")
    shared("real", "surrey-bluescreen", "cam7.png")
    assert _new(tmp_path, "--calibration", str(root / "calibration.txt"), "--frames", f"{root}/{{camera}}.png",
                "--up", "+y") == 0
    out = capsys.readouterr().out
    assert out.count("1 frame found") == 8 and "frames       0 (1 in every camera" in out
    scene = load_scene(tmp_path / "scene")
    assert scene.frames == range(0, 1) and scene.init is None
    with FrameReader(scene) as reader:
        assert reader.read(0)[7].shape == (1080, 1920, 3)


def test_scene_new_pose2sim(tmp_path, shared, capsys):
    root = shared("real", "pose2sim-demo")
    calib = shared("real", "pose2sim-demo", "calibration", "Calib_qualisys.toml")
    shared("real", "pose2sim-demo", "balancing-trial", "videos", "cam04.mp4")
    frames = f"{root}/balancing-trial/videos/cam{{index1:02d}}.mp4"
    assert _new(tmp_path, "--calibration", str(calib), "--frames", frames) == 2
    out = capsys.readouterr().out
    assert "cam01.mp4" in out and "1080x1920" in out and "size_policy" in out
    assert _new(tmp_path, "--calibration", str(calib), "--frames", frames, "--size-policy", "pad", "--force") == 0
    out = capsys.readouterr().out
    assert "cam_01, cam_02, cam_03, cam_04" in out and out.count("100 frames found") == 4 and "60 fps" in out
    scene = load_scene(tmp_path / "scene")
    assert scene.padded_cameras == ("cam_01", "cam_02")
    with FrameReader(scene) as reader:
        assert all(img.shape == (1920, 1088, 3) for img in reader.read(99))


def parsec_calibration(path: Path) -> None:
    """4 cameras Camera1..Camera4 at 640x480 (not PARSEC's: its Bouguet files are not read here)."""
    write_calibration(path, [f"Camera{i}" for i in range(1, 5)], size=(640, 480))


def test_scene_new_parsec_layout(tmp_path, shared, capsys):
    root = shared("real", "parsec-bodytrack-frame")
    for i in range(1, 5):
        shared("real", "parsec-bodytrack-frame", f"CAM{i}", "image0000.bmp")
        shared("real", "parsec-bodytrack-frame", f"FG{i}", "image0000.bmp")
    parsec_calibration(tmp_path / "calib.toml")
    assert _new(tmp_path, "--calibration", str(tmp_path / "calib.toml"),
                "--frames", f"{root}/CAM{{index1}}/image{{frame:04d}}.bmp",
                "--masks", f"{root}/FG{{index1}}/image{{frame:04d}}.bmp") == 0
    out = capsys.readouterr().out
    assert out.count("1 frame found (0, 640x480)") == 4 and "segmentation masks" in out
    scene = load_scene(tmp_path / "scene")
    with FrameReader(scene) as reader:
        images, masks = reader.read(0), reader.read_masks(0)
    assert all(img.shape == (480, 640, 3) for img in images)
    for m in masks:
        assert m.shape == (480, 640) and set(np.unique(m)) <= {0, 255} and 0.01 < (m > 0).mean() < 0.5
    # a wrong pattern names the key and the file pattern
    text = (tmp_path / "scene" / "scene.toml").read_text().replace("FG{index1}", "FG{index}")
    (tmp_path / "scene" / "scene.toml").write_text(text)
    ps = problems_of(tmp_path / "scene")
    assert any(p.startswith(f'{tmp_path / "scene" / "scene.toml"}: masks."*": no file matches {root}/FG0/')
               for p in ps), ps
