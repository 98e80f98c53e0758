"""FrameReader: PNG / JPG folders, videos (sequential and seeking), masks, size policy, errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.errors import InputError, SceneError
from stratapose.scene.reader import FrameReader
from stratapose.scene.sources import frame_ranges, image_info
from stratapose.body.layout import JOINTS
from stratapose.scene.load import load_scene

W, H = 48, 32


def write_scene(root: Path, cameras, frames, extra: str = "", people=("alice",)) -> Path:
    """scene.toml, calibration, person and init.json; the frames are written by each test."""
    root.mkdir(parents=True, exist_ok=True)
    cal = []
    for i, name in enumerate(cameras):
        cal.append(f'[c{i}]\nname = "{name}"\nsize = [{W}, {H}]\n'
                   f"matrix = [[50.0, 0.0, 24.0], [0.0, 50.0, 16.0], [0.0, 0.0, 1.0]]\n"
                   f"distortions = [0.0, 0.0, 0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, {0.1 * i}]\n"
                   f"translation = [0.0, 0.0, 3.0]\n")
    (root / "calibration.toml").write_text("\n".join(cal))
    (root / "people").mkdir(exist_ok=True)
    for pid in people:
        (root / "people" / f"{pid}.toml").write_text(f'format_version = 1\nid = "{pid}"\nheight = 1.8\n')
    init = {"frame": frames[0], "people": {p: {"joints": {j: [0.0, 0.1 * k, 1.0] for k, j in enumerate(JOINTS)}}
                                           for p in people}}
    (root / "init.json").write_text(json.dumps(init))
    ppl = "".join(f'[[people]]\nid = "{p}"\nmodel = "people/{p}.toml"\n' for p in people)
    (root / "scene.toml").write_text(f'format_version = 1\nfps = 30\nup = "-y"\n'
                                     f'calibration = "calibration.toml"\n{extra}\n{ppl}')
    return root


def pattern(frame: int, cam: int, w: int = W, h: int = H) -> np.ndarray:
    """A distinct smooth-ish BGR image per (frame, camera): survives lossy codecs recognisably."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = (x * 5 + frame * 20) % 256
    img[..., 1] = (y * 7 + cam * 60) % 256
    img[..., 2] = (frame * 37 + cam * 11) % 256
    return img


def write_images(root: Path, cam: str, cam_index: int, frames, ext: str, size=(W, H)) -> dict[int, np.ndarray]:
    d = root / "images" / cam
    d.mkdir(parents=True, exist_ok=True)
    out = {}
    for f in frames:
        img = pattern(f, cam_index, *size)
        assert cv2.imwrite(str(d / f"{f:06d}{ext}"), img)
        out[f] = img
    return out


def write_video(path: Path, fourcc: str, frames: int, cam_index: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 30.0, (W, H))
    assert vw.isOpened()
    for f in range(frames):
        vw.write(pattern(f, cam_index))
    vw.release()


def decode_all(path: Path) -> list[np.ndarray]:
    """Independent sequential decode of every frame with a fresh capture."""
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        out.append(img)
    cap.release()
    return out


def test_png_and_jpg_folders(tmp_path):
    root = write_scene(tmp_path / "s", ["p", "j"], [3, 4, 5])
    written = write_images(root, "p", 0, [3, 4, 5], ".png")
    write_images(root, "j", 1, [3, 4, 5], ".jpg")
    scene = load_scene(root)
    assert list(scene.frames) == [3, 4, 5]
    with FrameReader(scene) as reader:
        for f in (5, 3, 4):
            png, jpg = reader.read(f)
            assert png.dtype == np.uint8 and png.shape == (H, W, 3)
            np.testing.assert_array_equal(png, written[f])  # lossless
            ref = cv2.imread(str(root / "images" / "j" / f"{f:06d}.jpg"))
            np.testing.assert_array_equal(jpg, ref)
            assert np.abs(jpg.astype(int) - pattern(f, 1).astype(int)).mean() < 6
        with pytest.raises(InputError, match="outside the scene's frames 3-5"):
            reader.read(6)


@pytest.mark.parametrize("fourcc,ext", [("MJPG", ".avi"), ("mp4v", ".mp4")])
def test_video_sequential_and_seeking(tmp_path, fourcc, ext):
    n = 40
    root = write_scene(tmp_path / "s", ["v0", "v1"], [0])
    for i in range(2):
        write_video(root / "videos" / f"v{i}{ext}", fourcc, n, i)
    scene = load_scene(root)
    assert list(scene.frames) == list(range(n)) and scene.sources["v0"].kind == "video"
    truth = [decode_all(root / "videos" / f"v{i}{ext}") for i in range(2)]
    assert len(truth[0]) == n
    # frames still recognisable after the codec (so the comparison below means something)
    assert np.abs(truth[0][7].astype(int) - pattern(7, 0).astype(int)).mean() < 12
    order = [0, 1, 2, 5, 6, 30, 31, 10, 3, 39, 20, 21, 22]
    with FrameReader(scene) as reader:
        for f in order:
            imgs = reader.read(f)
            for i in range(2):
                np.testing.assert_array_equal(imgs[i], truth[i][f], err_msg=f"frame {f} camera {i}")
        stream = reader._videos["v0"]
        # 0-2 and 6 decoded in sequence, 5 by decoding ahead; 30, 10, 3, 39, 20 need a seek
        assert stream.seeks == 5
    # iter_frames with read-ahead gives the same frames in order
    with FrameReader(scene) as reader:
        got = [(f, imgs[1]) for f, imgs in reader.iter_frames(range(0, n, 3), prefetch=3)]
    assert [f for f, _ in got] == list(range(0, n, 3))
    for f, img in got:
        np.testing.assert_array_equal(img, truth[1][f])


def test_video_and_images_mixed_frames_must_agree(tmp_path):
    root = write_scene(tmp_path / "s", ["v", "i"], [2])
    write_video(root / "videos" / "v.avi", "MJPG", 10, 0)
    write_images(root, "i", 1, range(2, 6), ".png")
    scene = load_scene(root)
    assert list(scene.frames) == [2, 3, 4, 5]  # video frames 0-9 intersected with images 2-5
    with FrameReader(scene) as reader:
        v, i = reader.read(4)
    np.testing.assert_array_equal(v, decode_all(root / "videos" / "v.avi")[4])
    np.testing.assert_array_equal(i, pattern(4, 1))


def test_pad_policy_pads_right_and_bottom(tmp_path):
    root = write_scene(tmp_path / "s", ["a", "b"], [0, 1], extra='size_policy = "pad"')
    write_images(root, "a", 0, [0, 1], ".png")
    small = write_images(root, "b", 1, [0, 1], ".png", size=(W - 8, H - 3))
    masks = root / "masks"
    for cam, size in (("a", (W, H)), ("b", (W - 8, H - 3))):
        (masks / cam).mkdir(parents=True)
        for f in (0, 1):
            m = np.zeros(size[::-1], np.uint8)
            m[2:9, 3:12] = 1
            m[-4:, -5:] = 255
            cv2.imwrite(str(masks / cam / f"{f:06d}.png"), m)
    scene = load_scene(root)
    assert scene.padded_cameras == ("b",)
    assert scene.segmentation.method == "masks"
    with FrameReader(scene) as reader:
        a, b = reader.read(1)
        ma, mb = reader.read_masks(1)
    assert b.shape == (H, W, 3)
    np.testing.assert_array_equal(b, np.pad(small[1], ((0, 3), (0, 8), (0, 0)), mode="edge"))
    assert mb.shape == (H, W) and mb.dtype == np.uint8
    ref = np.zeros((H - 3, W - 8), np.uint8)
    ref[2:9, 3:12] = 1
    ref[-4:, -5:] = 255
    np.testing.assert_array_equal(mb, np.pad(ref, ((0, 3), (0, 8))))
    # a later frame of another size is caught when decoded
    cv2.imwrite(str(root / "images" / "a" / "000001.png"), np.zeros((H + 1, W, 3), np.uint8))
    with FrameReader(scene) as reader:
        with pytest.raises(InputError) as info:
            reader.read(1)
    assert str(root / "images" / "a" / "000001.png") in str(info.value)
    assert f"{W}x{H + 1}" in str(info.value) and f"{W}x{H}" in str(info.value)


def test_size_error_policy_on_a_later_frame(tmp_path):
    root = write_scene(tmp_path / "s", ["a"], [0, 1, 2])
    write_images(root, "a", 0, [0, 1, 2], ".png")
    bad = root / "images" / "a" / "000002.png"
    cv2.imwrite(str(bad), np.zeros((H - 1, W, 3), np.uint8))
    scene = load_scene(root)  # only the first frame is checked at load time
    with FrameReader(scene) as reader:
        reader.read(1)
        with pytest.raises(InputError) as info:
            reader.read(2)
    msg = str(info.value)
    assert str(bad) in msg and f"{W}x{H - 1}" in msg and f"{W}x{H}" in msg


def test_unreadable_and_missing_frames(tmp_path):
    root = write_scene(tmp_path / "s", ["a"], [0, 1, 2])
    write_images(root, "a", 0, [0, 1, 2], ".png")
    scene = load_scene(root)
    corrupt = root / "images" / "a" / "000001.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    gone = root / "images" / "a" / "000002.png"
    gone.unlink()
    with FrameReader(scene) as reader:
        with pytest.raises(InputError, match=str(corrupt)):
            reader.read(1)
        with pytest.raises(InputError, match=str(gone)):
            reader.read(2)
        with pytest.raises(InputError, match=str(root / "masks" / "a" / "000000.png")):
            reader.read_masks(0)


def test_bad_mask_labels_and_channels(tmp_path):
    root = write_scene(tmp_path / "s", ["a"], [0, 1], people=("alice", "bob"))
    write_images(root, "a", 0, [0, 1], ".png")
    (root / "masks" / "a").mkdir(parents=True)
    m = np.zeros((H, W), np.uint8)
    m[1:5, 1:5], m[10:20, 10:20], m[25:, 40:] = 1, 2, 255
    cv2.imwrite(str(root / "masks" / "a" / "000000.png"), m)
    m3 = m.copy()
    m3[0, 0] = 3
    cv2.imwrite(str(root / "masks" / "a" / "000001.png"), m3)
    scene = load_scene(root)
    with FrameReader(scene) as reader:
        np.testing.assert_array_equal(reader.read_masks(0)[0], m)
        # a value above P is a person, unlabelled (255)
        m255 = m.copy()
        m255[0, 0] = 255
        np.testing.assert_array_equal(reader.read_masks(1)[0], m255)
    # a colour mask is read as its grey level
    cv2.imwrite(str(root / "masks" / "a" / "000000.png"), np.dstack([m, m, m]))
    with FrameReader(load_scene(root)) as reader:
        np.testing.assert_array_equal(reader.read_masks(0)[0], m)
    cv2.imwrite(str(root / "masks" / "a" / "000000.png"), m.astype(np.uint16) * 100)
    with pytest.raises(SceneError, match="8-bit"):
        load_scene(root)


def test_video_frames_beyond_end(tmp_path):
    root = write_scene(tmp_path / "s", ["v"], [0], extra="frames = [0, 12]")
    write_video(root / "videos" / "v.avi", "MJPG", 10, 0)
    with pytest.raises(SceneError) as info:
        load_scene(root)
    (p,) = info.value.problems
    assert str(root / "videos" / "v.avi") in p and "10-12" in p


def test_image_info_matches_opencv(tmp_path):
    for ext, channels in ((".png", 3), (".jpg", 3)):
        p = tmp_path / f"x{ext}"
        cv2.imwrite(str(p), np.zeros((37, 53, 3), np.uint8))
        info = image_info(p)
        assert info.size == (53, 37) and info.channels == channels and info.depth == 8
    p = tmp_path / "g.png"
    cv2.imwrite(str(p), np.zeros((5, 9), np.uint16))
    info = image_info(p)
    assert info.size == (9, 5) and info.channels == 1 and info.depth == 16
    assert image_info(tmp_path / "missing.png") is None


def test_frame_ranges():
    assert frame_ranges([5, 0, 1, 2, 7, 8]) == "0-2, 5, 7-8"
    assert frame_ranges([]) == "none"


def test_jsonl_lines_leave_out_only_a_trailing_partial_line(tmp_path):
    import json as _json

    from stratapose.errors import InputError
    from stratapose.scene.frame_objects import jsonl_lines

    f = tmp_path / "poses.jsonl"
    f.write_text(_json.dumps({"frame": 0}) + "\n\n" + _json.dumps({"frame": 1}) + "\n" + '{"frame": 2, "peo')
    lines, cut = jsonl_lines(f)
    assert [no for no, _ in lines] == [1, 3] and [o["frame"] for _, o in lines] == [0, 1] and cut
    f.write_text(_json.dumps({"frame": 0}) + "\n")
    assert jsonl_lines(f) == ([(1, {"frame": 0})], False)
    f.write_text('{"frame": 0\n' + _json.dumps({"frame": 1}) + "\n")
    with pytest.raises(InputError, match="line 1: not valid JSON"):
        jsonl_lines(f)
    with pytest.raises(InputError, match="missing"):
        jsonl_lines(tmp_path / "nope.jsonl")
