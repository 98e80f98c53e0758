"""Scene folder reading and validation: every kind of problem, reported with its path."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from stratapose.errors import SceneError
from stratapose.body.layout import JOINTS
from stratapose.scene.frame_objects import joints_array, read_frame_objects
from stratapose.scene.load import load_scene

from scene_helpers import SIZE, build_scene, init_object  # noqa: E402


def problems_of(folder: Path) -> list[str]:
    with pytest.raises(SceneError) as info:
        load_scene(folder)
    return info.value.problems


def set_toml(folder: Path, old: str, new: str) -> None:
    p = folder / "scene.toml"
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))


def add_table(folder: Path, table: str) -> None:
    """Insert a TOML table before the [[people]] entries."""
    set_toml(folder, "[[people]]", f"{table}\n\n[[people]]")


def test_valid_scene_loads(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("a", "b", "c"), frames=range(4, 9), people=("alice", "bob"))
    scene = load_scene(folder)
    assert scene.rig.names == ("a", "b", "c")
    assert list(scene.frames) == [4, 5, 6, 7, 8]
    assert scene.person_ids == ("alice", "bob")
    assert scene.segmentation.method == "chroma"  # no masks/ folder
    assert scene.up == "+z" and scene.fps == 25.0 and scene.init_frame == 4
    np.testing.assert_array_equal(scene.init_joints()[1, :, 1], np.full(15, 0.2))
    assert scene.sources["b"].kind == "images" and scene.sources["b"].size == SIZE


def test_cameras_select_and_order(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("a", "b", "c"))
    set_toml(folder, "fps = 25.0", 'fps = 25.0\ncameras = ["c", "a"]')
    scene = load_scene(folder)
    assert scene.rig.names == ("c", "a")
    assert list(scene.sources) == ["c", "a"]


def test_missing_scene_toml(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "scene.toml").unlink()
    (p,) = problems_of(folder)
    assert str(folder / "scene.toml") in p and "missing" in p


def test_bad_toml_names_line(tmp_path):
    folder = build_scene(tmp_path / "s")
    set_toml(folder, "fps = 25.0", "fps = = 25.0")
    (p,) = problems_of(folder)
    assert str(folder / "scene.toml") in p and "line 3" in p


@pytest.mark.parametrize("old,new,key", [
    ("fps = 25.0", "fps = 25.0\ncolour = 3", "colour"),
    ('up = "+z"', 'up = "up"', "up"),
    ('up = "+z"', 'up = "z"', "up"),
    ("fps = 25.0", "fps = -1", "fps"),
    ("format_version = 1", "format_version = 2", "format_version"),
    ("fps = 25.0", 'fps = 25.0\nsize_policy = "crop"', "size_policy"),
    ("fps = 25.0", 'fps = 25.0\ncalibration_format = "vicon"', "calibration_format"),
    ("fps = 25.0", "fps = 25.0\nframes = [5, 2]", "frames"),
])
def test_bad_top_level_key(tmp_path, old, new, key):
    folder = build_scene(tmp_path / "s")
    set_toml(folder, old, new)
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'scene.toml'}: {key}")


@pytest.mark.parametrize("table,key", [
    ('[segmentation]\nmethod = "magic"\n', "segmentation.method"),
    ('[segmentation]\nmethod = "chroma"\nthresh = 3\n', "segmentation.thresh"),
    ('[segmentation]\nscreen = "red"\n', "segmentation.screen"),
    ('[segmentation]\nhue = [200]\n', "segmentation.hue"),
    ('[segmentation]\ns_min = 1.5\n', "segmentation.s_min"),
    ('[segmentation]\nmin_blob_px = -3\n', "segmentation.min_blob_px"),
])
def test_bad_segmentation(tmp_path, table, key):
    folder = build_scene(tmp_path / "s", segmentation=table)
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'scene.toml'}: {key}")


def test_segmentation_settings_and_default(tmp_path):
    folder = build_scene(tmp_path / "s", segmentation='[segmentation]\nscreen = "green"\nhue = [340, 20]\n'
                                                      'v_min = 0.25\nborder_px = 6\n')
    seg = load_scene(folder).segmentation
    assert seg.method == "chroma" and seg.chroma.screen == "green" and seg.chroma.hue == (340.0, 20.0)
    assert seg.chroma.v_min == 0.25 and seg.chroma.border_px == 6 and seg.chroma.s_min is None
    # without [segmentation], masks/ present -> masks
    folder = build_scene(tmp_path / "m", frames=range(2))
    for cam in ("cam0", "cam1"):
        (folder / "masks" / cam).mkdir(parents=True)
        for f in range(2):
            cv2.imwrite(str(folder / "masks" / cam / f"{f:06d}.png"), np.zeros(SIZE[::-1], np.uint8))
    assert load_scene(folder).segmentation.method == "masks"
    (folder / "masks" / "cam1" / "000001.png").unlink()
    (p,) = problems_of(folder)
    assert str(folder / "masks" / "cam1") in p and "1" in p


def test_background_method_needs_plates(tmp_path):
    folder = build_scene(tmp_path / "s", segmentation='[segmentation]\nmethod = "background"\n')
    ps = problems_of(folder)
    assert len(ps) == 2 and str(folder / "backgrounds" / "cam0.png") in ps[0]
    (folder / "backgrounds").mkdir()
    for cam in ("cam0", "cam1"):
        cv2.imwrite(str(folder / "backgrounds" / f"{cam}.png"), np.zeros((SIZE[1], SIZE[0], 3), np.uint8))
    assert load_scene(folder).segmentation.method == "background"


@pytest.mark.parametrize("bad_id", ["al ice", "al.ice", "", "émile"])
def test_bad_person_id(tmp_path, bad_id):
    folder = build_scene(tmp_path / "s")
    set_toml(folder, 'id = "alice"', f'id = "{bad_id}"')
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'scene.toml'}: people[0].id")


def test_missing_model_file(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "people" / "alice.toml").unlink()
    ps = problems_of(folder)
    assert any(str(folder / "people" / "alice.toml") in p and "missing" in p for p in ps)


def test_bad_person_file_is_reported(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "people" / "alice.toml").write_text('format_version = 1\nid = "alice"\nheight = 1.7\nwings = 2\n')
    ps = problems_of(folder)
    assert any(str(folder / "people" / "alice.toml") in p and "wings" in p for p in ps)


def test_person_file_id_must_match(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "people" / "alice.toml").write_text('format_version = 1\nid = "bob"\nheight = 1.7\n')
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'people' / 'alice.toml'}: id") and "alice" in p and "bob" in p


def test_frames_checked_without_calibration(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "calibration.toml").unlink()
    (folder / "images" / "cam1" / "000001.png").rename(folder / "images" / "cam1" / "1.png")
    set_toml(folder, "fps = 25.0", 'fps = 25.0\ncameras = ["cam0", "cam1"]')
    ps = problems_of(folder)
    assert len(ps) == 2
    assert str(folder / "calibration.toml") in ps[0]
    assert str(folder / "images" / "cam1" / "1.png") in ps[1]


def test_no_people_is_an_error(tmp_path):
    folder = build_scene(tmp_path / "s")
    text = (folder / "scene.toml").read_text()
    (folder / "scene.toml").write_text(text[: text.index("[[people]]")])
    ps = problems_of(folder)
    assert any(p.startswith(f"{folder / 'scene.toml'}: people") for p in ps)


def write_easymocap(folder: Path, names, size=SIZE) -> None:
    """intri.yml / extri.yml written with cv2.FileStorage, EasyMocap's layout."""
    for which in ("intri", "extri"):
        fs = cv2.FileStorage(str(folder / f"{which}.yml"), cv2.FILE_STORAGE_WRITE)
        fs.startWriteStruct("names", cv2.FILE_NODE_SEQ)
        for n in names:
            fs.write("", n)
        fs.endWriteStruct()
        for i, n in enumerate(names):
            if which == "intri":
                fs.write(f"K_{n}", np.array([[40.0, 0, SIZE[0] / 2], [0, 40.0, SIZE[1] / 2], [0, 0, 1]]))
                fs.write(f"dist_{n}", np.zeros((1, 5)))
                fs.write(f"H_{n}", size[1])
                fs.write(f"W_{n}", size[0])
            else:
                fs.write(f"R_{n}", np.array([[0.0], [0.2 * i], [0.0]]))
                fs.write(f"T_{n}", np.array([[0.0], [0.0], [4.0]]))
        fs.release()


def test_calibration_list_easymocap(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("c1", "c2"))
    (folder / "calibration.toml").unlink()
    write_easymocap(folder, ["c1", "c2"])
    set_toml(folder, 'calibration = "calibration.toml"', 'calibration = ["extri.yml", "intri.yml"]')
    scene = load_scene(folder)
    assert scene.rig.names == ("c1", "c2") and scene.rig["c2"].size == SIZE
    (folder / "extri.yml").unlink()
    (p,) = problems_of(folder)
    assert str(folder / "extri.yml") in p and "missing" in p
    set_toml(folder, 'calibration = ["extri.yml", "intri.yml"]', "calibration = 3")
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'scene.toml'}: calibration")


def test_missing_calibration(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "calibration.toml").unlink()
    (p,) = problems_of(folder)
    assert str(folder / "calibration.toml") in p and "missing" in p


def test_bad_calibration_file_names_it(tmp_path):
    folder = build_scene(tmp_path / "s")
    p = folder / "calibration.toml"
    p.write_text(p.read_text().replace("matrix = [[40.0", "matrix = [[-40.0", 1))
    (msg,) = problems_of(folder)
    assert str(p) in msg and "cam0" in msg


def test_camera_not_in_calibration(tmp_path):
    folder = build_scene(tmp_path / "s")
    set_toml(folder, "fps = 25.0", 'fps = 25.0\ncameras = ["cam1", "cam7"]')
    (p,) = problems_of(folder)
    assert p.startswith(f"{folder / 'scene.toml'}: cameras") and "cam7" in p


def test_files_key_not_a_camera(tmp_path):
    folder = build_scene(tmp_path / "s")
    add_table(folder, '[files]\ncam9 = "images/cam0"')
    ps = problems_of(folder)
    assert any(p.startswith(f"{folder / 'scene.toml'}: files.cam9") for p in ps)


def test_files_maps_camera_to_other_folder(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("cam_01", "cam_02"))
    (folder / "images" / "cam_01").rename(folder / "images" / "cam01")
    ps = problems_of(folder)
    assert any(str(folder / "images" / "cam_01") in p for p in ps)
    add_table(folder, '[files]\ncam_01 = "images/cam01"')
    scene = load_scene(folder)
    assert scene.sources["cam_01"].path == folder / "images" / "cam01"


def test_missing_image_folder(tmp_path):
    folder = build_scene(tmp_path / "s")
    for f in (folder / "images" / "cam1").iterdir():
        f.unlink()
    (folder / "images" / "cam1").rmdir()
    (p,) = problems_of(folder)
    assert str(folder / "images" / "cam1") in p and "cam1" in p


def test_images_and_video_for_one_camera(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "videos").mkdir()
    (folder / "videos" / "cam0.mp4").write_bytes(b"not really")
    (p,) = problems_of(folder)
    assert str(folder / "images" / "cam0") in p and "cam0.mp4" in p


def test_bad_image_name(tmp_path):
    folder = build_scene(tmp_path / "s")
    cv2.imwrite(str(folder / "images" / "cam0" / "frame7.png"), np.zeros((4, 4, 3), np.uint8))
    (p,) = problems_of(folder)
    assert str(folder / "images" / "cam0" / "frame7.png") in p


def test_non_contiguous_frames(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("cam0", "cam1", "cam2"), frames=range(8))
    for f in (3, 4):
        (folder / "images" / "cam1" / f"{f:06d}.png").unlink()
    (folder / "images" / "cam2" / "000006.png").unlink()
    # the frames present in every camera need not be contiguous (validate, show take them one by one)
    scene = load_scene(folder)
    assert scene.frames == (0, 1, 2, 5, 7) and not scene.contiguous
    # frames = [0, 2] picks a contiguous range present everywhere
    set_toml(folder, "fps = 25.0", "fps = 25.0\nframes = [0, 2]")
    assert list(load_scene(folder).frames) == [0, 1, 2]
    # and a range asking for absent frames names the camera and the frames
    set_toml(folder, "frames = [0, 2]", "frames = [0, 5]")
    (p,) = problems_of(folder)
    assert str(folder / "images" / "cam1") in p and "3-4" in p


def test_common_frames_trim_ends(tmp_path):
    folder = build_scene(tmp_path / "s", frames=range(6))
    (folder / "images" / "cam0" / "000005.png").unlink()
    (folder / "images" / "cam1" / "000000.png").unlink()
    (folder / "init.json").write_text(json.dumps(init_object(1, ["alice"])))
    assert list(load_scene(folder).frames) == [1, 2, 3, 4]


def test_wrong_image_size(tmp_path):
    folder = build_scene(tmp_path / "s")
    bad = folder / "images" / "cam1" / "000000.png"
    cv2.imwrite(str(bad), np.zeros((SIZE[1] - 2, SIZE[0] - 4, 3), np.uint8))
    (p,) = problems_of(folder)
    assert str(bad) in p and f"{SIZE[0] - 4}x{SIZE[1] - 2}" in p and f"{SIZE[0]}x{SIZE[1]}" in p


def test_wrong_image_size_pad_policy(tmp_path, caplog):
    folder = build_scene(tmp_path / "s", ext=".jpg")
    small = folder / "images" / "cam1" / "000000.jpg"
    cv2.imwrite(str(small), np.zeros((SIZE[1] - 2, SIZE[0] - 4, 3), np.uint8))
    set_toml(folder, "fps = 25.0", 'fps = 25.0\nsize_policy = "pad"')
    with caplog.at_level(logging.WARNING):
        scene = load_scene(folder)
    assert scene.padded_cameras == ("cam1",)
    assert any("cam1" in r.getMessage() and "pad" in r.getMessage() for r in caplog.records)
    # larger than the calibration is an error even with pad
    cv2.imwrite(str(small), np.zeros((SIZE[1], SIZE[0] + 1, 3), np.uint8))
    (p,) = problems_of(folder)
    assert str(small) in p and f"{SIZE[0] + 1}x{SIZE[1]}" in p


def test_init_missing(tmp_path):
    # a scene without init.json loads (validate, show); track refuses (tests/test_scene_patterns.py)
    folder = build_scene(tmp_path / "s")
    (folder / "init.json").unlink()
    scene = load_scene(folder)
    assert scene.init is None and scene.init_frame == 0


def test_init_missing_joint_nan_and_wrong_frame(tmp_path):
    folder = build_scene(tmp_path / "s", people=("alice", "bob"))
    obj = init_object(0, ["alice", "bob"])
    del obj["people"]["alice"]["joints"]["l_knee"]
    obj["people"]["bob"]["joints"]["head"] = [0.0, float("nan"), 1.0]
    (folder / "init.json").write_text(json.dumps(obj))  # json writes NaN
    ps = problems_of(folder)
    init = str(folder / "init.json")
    assert len(ps) == 2
    assert ps[0].startswith(f"{init}: people.alice.joints.l_knee") and "missing" in ps[0]
    assert ps[1].startswith(f"{init}: people.bob.joints.head") and "non-finite" in ps[1]
    (folder / "init.json").write_text(json.dumps(init_object(7, ["alice", "bob"])))
    (p,) = problems_of(folder)
    assert p.startswith(f"{init}: frame") and "7" in p and "0-2" in p
    obj = init_object(0, ["alice"])
    obj["people"]["alice"]["joints"]["nose"] = [0, 0, 0]
    (folder / "init.json").write_text(json.dumps(obj))
    ps = problems_of(folder)
    assert any(p.startswith(f"{init}: people.bob") for p in ps)
    assert any(p.startswith(f"{init}: people.alice.joints.nose") for p in ps)


def test_init_bad_json(tmp_path):
    folder = build_scene(tmp_path / "s")
    (folder / "init.json").write_text('{"frame": 0,\n "people": }')
    (p,) = problems_of(folder)
    assert str(folder / "init.json") in p and "line 2" in p


def test_groundtruth_lines(tmp_path):
    folder = build_scene(tmp_path / "s")
    good = init_object(0, ["alice"])
    partial = init_object(1, ["alice"])
    partial["people"]["alice"]["joints"]["l_wrist"] = None
    del partial["people"]["alice"]["joints"]["r_wrist"]
    lines = [json.dumps(good), json.dumps(partial), ""]
    gt = folder / "groundtruth.jsonl"
    gt.write_text("\n".join(lines))
    scene = load_scene(folder)
    objs = scene.groundtruth()
    assert [o["frame"] for o in objs] == [0, 1]
    j = joints_array(objs[1], "alice")
    assert np.isnan(j[JOINTS.index("l_wrist")]).all() and np.isnan(j[JOINTS.index("r_wrist")]).all()
    assert np.isfinite(np.delete(j, [JOINTS.index("l_wrist"), JOINTS.index("r_wrist")], 0)).all()
    bad = init_object(2, ["alice"])
    bad["people"]["alice"]["joints"]["pelvis"] = [1.0, 2.0]
    gt.write_text("\n".join([json.dumps(good), "{broken", json.dumps(bad), json.dumps(good)]) + "\n")
    ps = problems_of(folder)
    assert len(ps) == 3
    assert ps[0].startswith(f"{gt}: line 2") and "invalid JSON" in ps[0]
    assert ps[1].startswith(f"{gt}: line 3: people.alice.joints.pelvis")
    assert ps[2].startswith(f"{gt}: line 4") and "line 1" in ps[2]
    with pytest.raises(SceneError) as info:
        read_frame_objects(gt)
    assert len(info.value.problems) == 3


def test_several_problems_reported_together(tmp_path):
    folder = build_scene(tmp_path / "s", cameras=("cam0", "cam1"))
    set_toml(folder, 'up = "+z"', 'up = "north"\nwhatever = 1')
    set_toml(folder, 'id = "alice"', 'id = "al ice"')
    cv2.imwrite(str(folder / "images" / "cam0" / "000000.png"), np.zeros((5, 5, 3), np.uint8))
    (folder / "init.json").unlink()
    (folder / "groundtruth.jsonl").write_text("nonsense\n")
    ps = problems_of(folder)
    toml = str(folder / "scene.toml")
    expected = [f"{toml}: whatever", f"{toml}: up", f"{toml}: people[0].id",
                str(folder / "images" / "cam0" / "000000.png"), f"{folder / 'groundtruth.jsonl'}: line 1"]
    for e in expected:
        assert any(e in p for p in ps), (e, ps)
    assert len(ps) == len(expected)


def test_validate_command(tmp_path, capsys):
    folder = build_scene(tmp_path / "s", cameras=("a", "b"), frames=range(5))
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "a, b" in out and "0-4" in out and "alice" in out and "chroma" in out
    set_toml(folder, 'up = "+z"', 'up = "+w"\nbogus = 1')
    (folder / "init.json").unlink()
    assert main(["validate", str(folder)]) == 2
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    assert all(str(folder) in line for line in lines)
