"""The synthetic studio: camera ring geometry and the `synth` command's scene folders."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.synth.studio import camera_ring


def _cv_project(cam, X: np.ndarray) -> np.ndarray:
    """Pixels of world points X (N, 3) by OpenCV (independent of Camera.project)."""
    rvec, _ = cv2.Rodrigues(np.asarray(cam.R, float))
    uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), rvec, np.asarray(cam.t, float), np.asarray(cam.K), np.asarray(cam.dist))
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("n", [1, 3, 5, 8, 12])
def test_ring_geometry(n):
    rig = camera_ring(n, size=(640, 480), rng=np.random.default_rng(n))
    assert len(rig) == n and len(set(rig.names)) == n
    centres = np.array([c.centre for c in rig])
    # on a ring of radius ~4 m about the z axis, ~2.5 m up
    np.testing.assert_allclose(np.hypot(centres[:, 0], centres[:, 1]), 4.0, atol=0.15)
    np.testing.assert_allclose(centres[:, 2], 2.5, atol=0.15)
    # evenly spaced in azimuth (small jitter)
    az = np.sort(np.arctan2(centres[:, 1], centres[:, 0]) % (2 * np.pi))
    gaps = np.diff(np.concatenate([az, az[:1] + 2 * np.pi]))
    np.testing.assert_allclose(gaps, 2 * np.pi / n, atol=0.1)
    for cam in rig:
        R = np.asarray(cam.R)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        # world up +z appears as image "up" (camera -y), and the camera looks down at the centre
        assert R[1] @ np.array([0, 0, 1.0]) < -0.8
        uv = _cv_project(cam, np.array([[0.0, 0.0, 1.0]]))[0]
        assert abs(uv[0] - 319.5) < 0.1 * 640 and abs(uv[1] - 239.5) < 0.1 * 480
        k1, k2, p1, p2, k3 = cam.dist
        assert -0.1 <= k1 <= -0.05 and 0 <= k2 <= 0.02 and abs(p1) < 1e-3 and abs(p2) < 1e-3 and k3 == 0


@pytest.mark.parametrize("n,size", [(3, (160, 120)), (5, (640, 480)), (12, (320, 240))])
def test_action_circle_in_view(n, size):
    """A person (up to 2.2 m, 0.3 m around the body centre) anywhere in the 3 m circle is in every view."""
    rng = np.random.default_rng(1)
    rig = camera_ring(n, size=size, rng=np.random.default_rng(7))
    r = 1.5 * np.sqrt(rng.uniform(0, 1, 4000)) + rng.uniform(0, 0.3, 4000)
    a = rng.uniform(0, 2 * np.pi, 4000)
    X = np.stack([r * np.cos(a), r * np.sin(a), rng.uniform(0.0, 2.2, 4000)], axis=1)
    w, h = size
    for cam in rig:
        assert (X @ np.asarray(cam.R)[2] + cam.t[2] > 0.5).all()
        uv = _cv_project(cam, X)
        inside = (uv[:, 0] + 0.5 >= 0) & (uv[:, 0] + 0.5 < w) & (uv[:, 1] + 0.5 >= 0) & (uv[:, 1] + 0.5 < h)
        assert inside.all(), f"{cam.name}: {np.count_nonzero(~inside)} points outside the image"
        # the person is not tiny either: the circle spans at least a third of the image height
        assert np.ptp(uv[:, 1]) > h / 3


def test_ring_rays_invert_projection_at_the_corners():
    """The distortion stays invertible over the whole image (rays of corner pixels reproject)."""
    cam = camera_ring(4, rng=np.random.default_rng(3))[0]
    corners = np.array([[0.0, 0.0], [639.0, 0.0], [0.0, 479.0], [639.0, 479.0], [319.5, 239.5]])
    d = cam.rays(corners)
    assert np.isfinite(d).all()
    X = cam.centre + 3.0 * d
    np.testing.assert_allclose(_cv_project(cam, X), corners, atol=1e-6)


def test_ring_seeded():
    a = camera_ring(5, rng=np.random.default_rng(0))
    b = camera_ring(5, rng=np.random.default_rng(0))
    c = camera_ring(5, rng=np.random.default_rng(1))
    assert a == b and a != c


@pytest.mark.parametrize("bad", [dict(n=0), dict(n=2.5), dict(n=3, size=(8, 8)), dict(n=3, radius=1.0)])
def test_ring_bad_input(bad):
    with pytest.raises(InputError):
        camera_ring(**bad)


# ------------------------------------------------------------------ the synth and show commands
from stratapose.cli import main  # noqa: E402

SMALL = ["--cameras", "3", "--size", "160x120", "--no-progress"]


def _tree_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def bump_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "bump"
    assert main(["synth", str(out), "--people", "2", "--motion", "bump", "--num-frames", "12", "--fps", "5",
                 "--cameras", "3", "--size", "320x240", "--seed", "4", "--no-progress"]) == 0
    return out


def test_synth_scene_loads_and_validates(bump_scene, capsys):
    import tomllib

    from stratapose.body.person import Person
    from stratapose.scene.load import load_scene

    scene = load_scene(bump_scene)
    assert scene.person_ids == ("alice", "bob")
    assert len(scene.rig) == 3 and all(c.size == (320, 240) for c in scene.rig)
    assert list(scene.frames) == list(range(12)) and scene.init_frame == 0
    assert scene.segmentation.method == "chroma" and scene.up == "+z" and scene.fps == 5.0
    cfg = tomllib.loads((bump_scene / "scene.toml").read_text())
    assert cfg["format_version"] == 1 and cfg["calibration_format"] == "anipose"
    assert cfg["calibration"] == "calibration.toml" and cfg["name"] == "bump"
    for pid in ("alice", "bob"):
        assert Person.load(bump_scene / "people" / f"{pid}.toml").id == pid
    assert main(["validate", str(bump_scene)]) == 0
    capsys.readouterr()
    # ground truth: one line per frame, all 15 joints; init.json is the first frame's
    lines = (bump_scene / "groundtruth.jsonl").read_text().splitlines()
    truth = [json.loads(line) for line in lines]
    assert [t["frame"] for t in truth] == list(range(12))
    assert json.loads((bump_scene / "init.json").read_text()) == truth[0]
    from stratapose.body.layout import JOINTS

    for t in truth:
        for pid in ("alice", "bob"):
            assert list(t["people"][pid]["joints"]) == list(JOINTS)
    # numbers are written with repr: reading back gives the same floats
    assert json.dumps(truth[3]) == lines[3]


def test_synth_bump_masks_hold_both_people_in_view(bump_scene):
    """Both people are labelled in every view of every frame, and nobody leaves the image."""
    import cv2 as cv

    for cam in ("cam00", "cam01", "cam02"):
        for f in range(12):
            m = cv.imread(str(bump_scene / "masks" / cam / f"{f:06d}.png"), cv.IMREAD_UNCHANGED)
            assert m.dtype == np.uint8 and m.shape == (240, 320)
            assert set(np.unique(m)) == {0, 1, 2}, (cam, f)
            border = np.concatenate([m[0], m[-1], m[:, 0], m[:, -1]])
            assert not border.any(), (cam, f)
            img = cv.imread(str(bump_scene / "images" / cam / f"{f:06d}.jpg"))
            assert img.shape == (240, 320, 3)


def test_synth_truth_matches_masks(bump_scene):
    """The ground-truth joints project inside their person's silhouette (to within 2 px)."""
    import cv2 as cv

    from stratapose.scene.load import load_scene

    scene = load_scene(bump_scene)
    truth = scene.groundtruth()
    inside = []
    for cam in scene.rig:
        for f in (0, 6, 11):
            m = cv.imread(str(bump_scene / "masks" / cam.name / f"{f:06d}.png"), cv.IMREAD_UNCHANGED)
            for label, pid in enumerate(scene.person_ids, 1):
                from stratapose.scene.frame_objects import joints_array

                J = joints_array(truth[f], pid)
                uv = np.floor(cam.project(J) + 0.5).astype(int)
                near = cv.dilate((m > 0).astype(np.uint8), np.ones((5, 5), np.uint8))
                inside.append(near[uv[:, 1], uv[:, 0]] > 0)
    assert np.mean(inside) > 0.98


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every background region that does not reach the border filled (flood fill)."""
    import cv2 as cv

    h, w = mask.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = mask
    reach = pad.copy()
    cv.floodFill(reach, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 2)
    return (reach[1:-1, 1:-1] != 2)


def test_synth_keying_matches_rendered_masks(bump_scene):
    """Chroma keying of the JPEG frames with the scene's settings against the rendered masks.

    The keyer fills holes by design (background enclosed by the body, e.g. between two people's
    touching arms), so the reference is the rendered mask with its holes filled; the raw masks
    must agree nearly as well.
    """
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.load import load_scene
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    scene = load_scene(bump_scene)
    sil = Silhouettes(scene)
    with FrameReader(scene) as reader:
        for f in (0, 5, 11):
            keyed = sil.masks(f)
            truth = reader.read_masks(f)
            for cam, k, m in zip(scene.rig.names, keyed, truth):
                k = k > 0
                filled = _fill_holes((m > 0).astype(np.uint8))
                iou = (k & filled).sum() / (k | filled).sum()
                assert iou > 0.98, f"{cam} frame {f}: IoU {iou:.3f} against the hole-filled rendered mask"
                raw = (k & (m > 0)).sum() / (k | (m > 0)).sum()
                assert raw > 0.9, f"{cam} frame {f}: IoU {raw:.3f} against the rendered mask"


def test_synth_same_seed_same_bytes(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, "1"), (b, "1"), (c, "2")):
        assert main(["synth", str(out), "--num-frames", "2", "--seed", seed, *SMALL]) == 0
    da, db, dc = _tree_digest(a), _tree_digest(b), _tree_digest(c)
    assert da == db
    assert len(da) == 5 + 2 * 3 * 2  # scene, calibration, person, init, truth; 2 frames x 3 cams x image+mask
    assert da["images/cam00/000000.jpg"] != dc["images/cam00/000000.jpg"]


def test_synth_model_error_mismatches_only_the_tracking_model(tmp_path):
    from stratapose.body.person import load_person
    from stratapose.scene.frame_objects import joints_array
    from stratapose.scene.load import load_scene

    a, b = tmp_path / "true", tmp_path / "off"
    assert main(["synth", str(a), "--num-frames", "2", "--seed", "4", *SMALL]) == 0
    assert main(["synth", str(b), "--num-frames", "2", "--seed", "4", "--model-error", "0.03,0.1,0.02", *SMALL]) == 0
    da, db = _tree_digest(a), _tree_digest(b)
    changed = {k for k in da if da[k] != db[k]}
    assert changed == {"people/alice.toml", "init.json"}  # images, masks, truth, calibration stay true
    pa, pb = load_person(a / "people" / "alice.toml"), load_person(b / "people" / "alice.toml")
    for k, v in pa.lengths.items():
        assert pb.lengths[k] == pytest.approx(1.03 * v)
    for k, v in pa.radii.items():
        np.testing.assert_allclose(pb.radii[k], 1.1 * np.asarray(v))
    sb = load_scene(b)
    noise = sb.init_joints()[0] - joints_array(sb.groundtruth()[0], "alice")
    assert 0.012 < noise.std() < 0.028 and abs(noise.mean()) < 0.01  # 45 draws of N(0, 2 cm)
    for bad in ("0.03,0.1", "x,0,0", "0,0,-1", "-1,0,0"):
        assert main(["synth", str(tmp_path / "bad"), f"--model-error={bad}", *SMALL]) == 2, bad


def test_synth_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["synth", str(out), "--people", "1", "--motion", "bump", *SMALL]) == 2
    assert "two people" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
    for bad in (["--size", "160by120"], ["--cameras", "0"], ["--num-frames", "0"], ["--fps", "-3"],
                ["--motion", "run"], ["--motion", str(tmp_path / "missing.bvh")]):
        assert main(["synth", str(out), *SMALL, *bad]) == 2, bad
        err = capsys.readouterr().err
        assert "error:" in err
    # an existing scene is not overwritten without --force
    assert main(["synth", str(out), "--num-frames", "1", *SMALL]) == 0
    assert main(["synth", str(out), "--num-frames", "1", *SMALL]) == 2
    assert "--force" in capsys.readouterr().err
    (out / "images" / "cam00" / "000007.jpg").write_bytes(b"stale")
    assert main(["synth", str(out), "--num-frames", "1", "--force", *SMALL]) == 0
    assert not (out / "images" / "cam00" / "000007.jpg").exists()


def test_synth_walk_stays_in_view(tmp_path):
    """A default walk (here 4 s at 5 fps) keeps the person inside every view, not touching the border."""
    import cv2 as cv

    out = tmp_path / "walk"
    assert main(["synth", str(out), "--num-frames", "20", "--fps", "5", "--cameras", "4", "--size", "160x120",
                 "--no-progress"]) == 0
    for m_path in sorted((out / "masks").rglob("*.png")):
        m = cv.imread(str(m_path), cv.IMREAD_UNCHANGED)
        assert (m == 1).sum() > 100, m_path
        assert not np.concatenate([m[0], m[-1], m[:, 0], m[:, -1]]).any(), m_path


def test_show_writes_a_sheet(bump_scene, tmp_path, capsys):
    import cv2 as cv

    sheet = tmp_path / "sheet.png"
    assert main(["show", str(bump_scene), "--frame", "6", "-o", str(sheet), "--full"]) == 0
    img = cv.imread(str(sheet))
    # 3 whole views of 320x240 unscaled in a 2-column grid with 4 px gaps, the legend below
    assert img.shape[1:] == (4 + 2 * (320 + 4), 3) and img.shape[0] > 4 + 2 * (240 + 4)
    # the skeleton is drawn: the sheet differs from the bare frame in the first tile
    frame = cv.imread(str(bump_scene / "images" / "cam00" / "000006.jpg"))
    assert np.abs(img[4:244, 4:324].astype(int) - frame.astype(int)).max() > 100
    # a wide rig is scaled down under 2000 px
    assert main(["show", str(bump_scene), "--frame", "6", "-o", str(sheet), "--max-width", "500"]) == 0
    assert cv.imread(str(sheet)).shape[1] <= 500
    assert main(["show", str(bump_scene), "--frame", "99", "-o", str(sheet)]) == 2
    capsys.readouterr()


def test_show_draws_tracked_outlines(bump_scene, tmp_path, capsys):
    import cv2 as cv

    from stratapose.body.kinematics import inverse
    from stratapose.scene.frame_objects import joints_array
    from stratapose.scene.load import load_scene

    scene = load_scene(bump_scene)
    truth = scene.groundtruth()[6]
    poses = {"frame": 6, "people": {}}
    for pid in scene.person_ids:
        params = inverse(joints_array(truth, pid), scene.person(pid))
        poses["people"][pid] = {"joints": truth["people"][pid]["joints"], "params": [float(v) for v in params],
                                "lost": ["l_leg"] if pid == "bob" else []}
    path = tmp_path / "poses.jsonl"
    path.write_text(json.dumps({**poses, "frame": 5}) + "\n" + json.dumps(poses) + "\n")
    plain, over = tmp_path / "plain.png", tmp_path / "over.png"
    assert main(["show", str(bump_scene), "--frame", "6", "-o", str(plain), "--full"]) == 0
    assert main(["show", str(bump_scene), "--frame", "6", "-o", str(over), "--poses", str(path), "--full"]) == 0
    grid = 4 + 2 * (240 + 4)   # the views; the legends below them differ
    a, b = cv.imread(str(plain))[:grid], cv.imread(str(over))[:grid]
    assert a.shape == b.shape and (np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 60).sum() > 200
    red = (b[..., 2] > 200) & (b[..., 1] < 60) & (b[..., 0] < 60)
    assert red.sum() > 20  # the lost part is marked in red
    bad = dict(poses)
    bad["people"] = {"alice": {**poses["people"]["alice"], "params": [0.0] * 21}}
    path.write_text(json.dumps(bad) + "\n")
    assert main(["show", str(bump_scene), "--frame", "6", "-o", str(over), "--poses", str(path)]) == 2
    assert "22 finite numbers" in capsys.readouterr().err
    assert main(["show", str(bump_scene), "--frame", "7", "-o", str(over), "--poses", str(path)]) == 2
