"""Synthetic takes of three and four people, --placement, --no-init and --height-only.

Checked against computations made here: the BVH retargeted and moved by a similarity
fitted to the truth (which must be the documented placement), per-person renders for the
z-buffer order of the masks, Camera.project for the view, the TOML text of the person files.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.body.layout import JOINTS
from stratapose.body.person import Person
from stratapose.cli import main
from stratapose.scene.frame_objects import joints_array

SMALL = ["--cameras", "3", "--size", "160x120", "--no-progress"]
IDS = ("alice", "bob", "carol", "dave")
WALK = ("bandai", "dataset-1_walk_normal_001.bvh")
BYE = ("bandai", "dataset-1_bye_normal_001.bvh")
CMU = ("cmu", "131_01.bvh")


def _truth(folder: Path) -> np.ndarray:
    """Ground-truth joints (F, P, 15, 3) of a scene, read from groundtruth.jsonl."""
    ids = tomllib.loads((folder / "scene.toml").read_text())["people"]
    out = []
    for line in (folder / "groundtruth.jsonl").read_text().splitlines():
        obj = json.loads(line)
        out.append([[obj["people"][p["id"]]["joints"][n] for n in JOINTS] for p in ids])
    return np.array(out, float)


def _rig(folder: Path):
    from stratapose.cameras.calibration.anipose import read_anipose

    return read_anipose(folder / "calibration.toml")


def _mask(folder: Path, cam: str, f: int) -> np.ndarray:
    return cv2.imread(str(folder / "masks" / cam / f"{f:06d}.png"), cv2.IMREAD_UNCHANGED)


def _check_apart_and_in_view(folder: Path, people: int, min_distance: float) -> None:
    """Pelvises at least ``min_distance`` apart at every frame; every joint of the first frame
    projects inside every image (10 % margin), and every label shows in some view of frame 0."""
    truth = _truth(folder)
    assert truth.shape[1] == people
    pel = truth[:, :, 0, :2]
    d = np.linalg.norm(pel[:, :, None] - pel[:, None], axis=-1)
    d[:, np.arange(people), np.arange(people)] = np.inf
    assert d.min() > min_distance, d.min()
    seen = set()
    for cam in _rig(folder):
        w, h = cam.size
        uv = cam.project(truth[0].reshape(-1, 3))
        assert ((uv[:, 0] > 0.1 * w) & (uv[:, 0] < 0.9 * w) & (uv[:, 1] > 0.05 * h) & (uv[:, 1] < 0.95 * h)).all(), cam.name
        m = _mask(folder, cam.name, 0)
        assert not np.concatenate([m[0], m[-1], m[:, 0], m[:, -1]]).any(), cam.name
        seen |= set(np.unique(m).tolist())
    assert seen == set(range(people + 1))


# ------------------------------------------------------------------ procedural motions


@pytest.mark.parametrize("motion,people", [("walk", 3), ("walk", 4), ("wave", 3), ("wave", 4)])
def test_procedural_people_are_rotated_copies(tmp_path, motion, people):
    out = tmp_path / motion
    assert main(["synth", str(out), "--people", str(people), "--motion", motion, "--num-frames", "4",
                 "--seed", "2", *SMALL]) == 0
    scene = tomllib.loads((out / "scene.toml").read_text())
    assert [p["id"] for p in scene["people"]] == list(IDS[:people])
    truth = _truth(out)
    pel = truth[:, :, 0, :2]
    angle = np.arctan2(pel[..., 1], pel[..., 0])
    radius = np.linalg.norm(pel, axis=-1)
    for p in range(1, people):
        turn = np.angle(np.exp(1j * (angle[:, p] - angle[:, 0] - 2 * np.pi * p / people)))
        np.testing.assert_allclose(turn, 0.0, atol=0.03)  # 2 pi p / P further round
        np.testing.assert_allclose(radius[:, p], radius[:, 0], atol=0.04)  # sway / gait phase only
    if motion == "wave":
        np.testing.assert_allclose(radius, 1.1, atol=0.03)
    else:
        assert (radius > 1.2).all() and (radius < 1.5).all()
    heights = [Person.load(out / "people" / f"{pid}.toml").height for pid in IDS[:people]]
    assert heights == [1.72, 1.65, 1.80, 1.58][:people]
    _check_apart_and_in_view(out, people, 1.2 if motion == "wave" else 1.5)


def test_bump_stays_two_people(tmp_path, capsys):
    for n in ("3", "4"):
        assert main(["synth", str(tmp_path / "b"), "--people", n, "--motion", "bump", *SMALL]) == 2
        assert "--people 2" in capsys.readouterr().err


# ------------------------------------------------------------------ the masks' z-buffer order


@pytest.fixture(scope="module")
def four_walkers(tmp_path_factory):
    out = tmp_path_factory.mktemp("people") / "walk4"
    assert main(["synth", str(out), "--people", "4", "--motion", "walk", "--num-frames", "3", "--seed", "5",
                 "--cameras", "4", "--size", "200x150", "--no-progress"]) == 0
    return out


def test_masks_label_the_nearest_person(four_walkers):
    """Each mask pixel holds the label of the person nearest the camera there (each person
    rendered alone, depths compared here), and the overlaps are many pixels."""
    from stratapose.body.models.neck25 import Neck25
    from stratapose.synth.render import Body, Renderer, clothing_for

    truth = _truth(four_walkers)
    persons = [Person.load(four_walkers / "people" / f"{pid}.toml") for pid in IDS]
    models = [Neck25(p) for p in persons]
    overlap = 0
    for cam in _rig(four_walkers):
        renderer = Renderer(cam)
        for f in (0, 2):
            depths = []
            for i, (person, model) in enumerate(zip(persons, models)):
                R, t = model.segment_frames_from_joints(truth[f : f + 1, i])
                body = Body(model.shapes(), R[0], t[0], clothing_for(i, np.random.default_rng(0)), i + 1,
                            0.5 * person.lengths["torso"])
                depths.append(renderer.render([body], np.random.default_rng(0), noise=False).depth)
            depths = np.stack(depths)
            hit = np.isfinite(depths)
            expected = np.where(hit.any(0), np.argmin(np.where(hit, depths, np.inf), 0) + 1, 0)
            both = hit.sum(0) >= 2
            overlap += int(both.sum())
            m = _mask(four_walkers, cam.name, f)
            assert np.mean(m == expected) > 0.999, (cam.name, f)
            if both.any():
                assert np.mean(m[both] == expected[both]) > 0.99, (cam.name, f)
    assert overlap > 50  # the check has overlaps to judge


def test_four_people_key_cleanly_and_look_different(four_walkers):
    """Chroma keying finds all four (distinct, non-blue clothing), and their mean colours differ."""
    from stratapose.scene.load import load_scene
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    scene = load_scene(four_walkers)
    keyed = Silhouettes(scene).masks(0)
    with FrameReader(scene) as reader:
        truth = reader.read_masks(0)
    means = {i: [] for i in range(1, 5)}
    for cam, k, m in zip(scene.rig.names, keyed, truth):
        iou = ((k > 0) & (m > 0)).sum() / ((k > 0) | (m > 0)).sum()
        assert iou > 0.85, (cam, iou)
        img = cv2.imread(str(four_walkers / "images" / cam / "000000.jpg")).astype(float)
        for i in means:
            if (m == i).sum() > 30:
                means[i].append(img[m == i].mean(0))
    colours = np.array([np.mean(v, 0) for v in means.values()])
    d = np.linalg.norm(colours[:, None] - colours[None], axis=-1)
    assert d[np.triu_indices(4, 1)].min() > 8, d


# ------------------------------------------------------------------ BVH takes


def _similarity(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Scale, rotation (3, 3) and shift with ``dst ~ s R src + t`` (Umeyama), points (N, 3)."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, sv, vt = np.linalg.svd(b.T @ a)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    R = u @ d @ vt
    s = float(np.trace(np.diag(sv) @ d) / (a**2).sum())
    return s, R, md - s * R @ ms


def _retargeted(path: Path, frames: int, fps: float) -> np.ndarray:
    """The BVH's 15 joints (F, 15, 3) in metres, z up, at ``fps`` (before any placement)."""
    from stratapose.synth.bvh import read_bvh
    from stratapose.synth.retarget import bvh_motion

    return bvh_motion(read_bvh(path), fps, up="+z")[:frames]


def _check_placed(truth: np.ndarray, raw: np.ndarray, scale: float, centre, heading: float | None) -> None:
    """``truth (F, 15, 3)`` is ``raw`` scaled by ``scale``, turned about z and shifted: the pelvis
    path's box centred on ``centre``, the travel (or facing) along ``heading`` (radians)."""
    s, R, t = _similarity(raw.reshape(-1, 3), truth.reshape(-1, 3))
    assert s == pytest.approx(scale, abs=1e-9)
    np.testing.assert_allclose(s * raw.reshape(-1, 3) @ R.T + t, truth.reshape(-1, 3), atol=1e-9)
    np.testing.assert_allclose(R[2], [0, 0, 1], atol=1e-9)  # a turn about the vertical only
    lo, hi = truth[:, 0, :2].min(0), truth[:, 0, :2].max(0)
    np.testing.assert_allclose(0.5 * (lo + hi), centre, atol=1e-9)
    if heading is None:
        return
    travel = truth[-1, 0, :2] - truth[0, 0, :2]
    tol = 1e-6
    if np.linalg.norm(travel) >= 0.3:
        direction = np.arctan2(travel[1], travel[0])
    else:  # a median of unit vectors turns with the take only nearly
        tol = 1e-3
        fwd = np.cross(truth[:, 9] - truth[:, 12], [0.0, 0.0, 1.0])[:, :2]
        fwd = np.median(fwd / np.linalg.norm(fwd, axis=1, keepdims=True), 0)
        direction = np.arctan2(fwd[1], fwd[0])
    assert np.angle(np.exp(1j * (direction - heading))) == pytest.approx(0.0, abs=tol)


def test_four_bvh_takes_on_the_ring(shared, tmp_path):
    files = [shared("motion", *WALK), shared("motion", *BYE), shared("motion", *CMU), shared("motion", *WALK)]
    out = tmp_path / "bvh4"
    assert main(["synth", str(out), "--people", "4", "--motion", ",".join(map(str, files)), "--num-frames", "12",
                 "--fps", "10", *SMALL]) == 0
    truth = _truth(out)
    for p, path in enumerate(files):
        a = 2 * np.pi * p / 4
        raw = _retargeted(path, 12, 10.0)
        travels = np.linalg.norm(raw[-1, 0, :2] - raw[0, 0, :2]) >= 0.3
        heading = a + (np.pi / 2 if travels else np.pi)  # tangent counter-clockwise, or facing the centre
        _check_placed(truth[:, p], raw, 1.0, [np.cos(a), np.sin(a)], heading)
    _check_apart_and_in_view(out, 4, 0.9)


def test_one_bvh_for_three_people_and_explicit_placement(shared, tmp_path):
    from stratapose.synth.take import synthesise

    path = shared("motion", *WALK)
    raw = _retargeted(path, 10, 10.0)
    out = tmp_path / "ring3"
    synthesise(out, people=3, motion=str(path), num_frames=10, fps=10.0, cameras=3, size=(160, 120))
    truth = _truth(out)
    for p, scale in enumerate((1.0, 0.96, 1.04)):
        a = 2 * np.pi * p / 3
        _check_placed(truth[:, p], raw, scale, [np.cos(a), np.sin(a)], a + np.pi / 2)
    _check_apart_and_in_view(out, 3, 1.3)
    heights = [Person.load(out / "people" / f"{pid}.toml").height for pid in IDS[:3]]
    np.testing.assert_allclose(np.array(heights) / heights[0], [1.0, 0.96, 1.04])

    out = tmp_path / "slots"
    synthesise(out, people=3, motion=[str(path)] * 3, num_frames=10, fps=10.0, cameras=3, size=(160, 120),
               placement="-0.8:0:90, 0.8:0:270, 0:1:0")
    truth = _truth(out)
    for p, (centre, deg) in enumerate((((-0.8, 0), 90), ((0.8, 0), 270), ((0, 1), 0))):
        _check_placed(truth[:, p], raw, 1.0, centre, np.radians(deg))


# ------------------------------------------------------------------ scenes as a user starts them


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_no_init_and_height_only(tmp_path, capsys):
    full, user = tmp_path / "full", tmp_path / "user"
    args = ["--people", "3", "--motion", "wave", "--num-frames", "2", "--seed", "1", *SMALL]
    assert main(["synth", str(full), *args]) == 0
    assert main(["synth", str(user), *args, "--no-init", "--height-only"]) == 0
    assert not (user / "init.json").exists() and (full / "init.json").is_file()
    a, b = _digest(full), _digest(user)
    assert set(a) - set(b) == {"init.json"}
    changed = {k for k in b if a[k] != b[k]}
    assert changed == {f"people/{pid}.toml" for pid in IDS[:3]}  # images, masks, truth stay true
    for pid in IDS[:3]:
        text = (user / "people" / f"{pid}.toml").read_text()
        data = tomllib.loads(text)
        assert set(data) == {"format_version", "id", "height"} and data["id"] == pid
        true = Person.load(full / "people" / f"{pid}.toml")
        assert data["height"] == true.height
        assert Person.load(user / "people" / f"{pid}.toml") == Person.from_height(pid, true.height)
    # the scene is valid without init.json (stratapose init writes one) and says it has none
    capsys.readouterr()
    assert main(["validate", str(user)]) == 0
    said = capsys.readouterr()
    assert "no init.json" in said.out + said.err
    # --no-init with --model-error L,R,0: the scaled people, still no init.json
    off = tmp_path / "off"
    assert main(["synth", str(off), *args, "--no-init", "--model-error", "0.05,0.1,0"]) == 0
    assert not (off / "init.json").exists()
    assert Person.load(off / "people" / "bob.toml").lengths["thigh"] == pytest.approx(
        1.05 * Person.load(full / "people" / "bob.toml").lengths["thigh"])


@pytest.mark.parametrize("extra,flag", [
    (["--people", "3", "--motion", "a.bvh,b.bvh"], "--motion"),
    (["--people", "2", "--motion", "walk,wave"], "--motion"),
    (["--people", "5"], "--people"),
    (["--motion", "walk", "--placement", "ring"], "--placement"),
    (["--height-only", "--model-error", "0.03,0.1,0.02"], "--height-only"),
    (["--no-init", "--model-error", "0.03,0.1,0.02"], "--no-init"),
])
def test_bad_combinations_exit_2_naming_the_flag(tmp_path, capsys, extra, flag):
    out = tmp_path / "bad"
    assert main(["synth", str(out), *SMALL, *extra]) == 2
    assert flag in capsys.readouterr().err
    assert not out.exists()


def test_bad_placement_and_counts(shared, tmp_path, capsys):
    path = str(shared("motion", *BYE))
    for extra in (["--placement", "ring:x"], ["--placement", "ring:3"], ["--placement", "0:0,1:0"],
                  ["--placement", "0:0:a,1:0,2:0"], ["--motion", f"{path},{path}"]):
        assert main(["synth", str(tmp_path / "bad"), "--people", "3", "--motion", path, *SMALL, *extra]) == 2, extra
        err = capsys.readouterr().err
        assert ("--placement" if extra[0] == "--placement" else "--motion") in err, err
