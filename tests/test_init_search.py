"""The automatic start pose: the visual hull's floor-plan blobs, the matching of blobs to
people by height, and the annealed search on synthetic takes whose truth is known (the
search never reads init.json or groundtruth.jsonl: the truth is compared afterwards).
Headings are varied by turning the camera rig about the vertical axis (the same images seen
by a turned studio: the truth turns with it)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import stratapose
from stratapose.cameras.rig import CameraRig
from stratapose.cli import main
from stratapose.errors import InputError
from stratapose.scene.frame_objects import joints_array
from stratapose.tracking.hull import Blob, blobs, carve, floor_frame
from stratapose.tracking.init_search import InitSettings, match_blobs, mirror_labels, search_start_pose


def _synth(folder: Path, people: int, frames: int = 2, motion: str = "walk") -> Path:
    assert main(["synth", str(folder), "--people", str(people), "--motion", motion, "--num-frames", str(frames),
                 "--no-progress"]) == 0
    return folder


@pytest.fixture(scope="module")
def one(tmp_path_factory) -> Path:
    return _synth(tmp_path_factory.mktemp("init1") / "s", 1)


@pytest.fixture(scope="module")
def two(tmp_path_factory) -> Path:
    """Two people walking on opposite sides of a circle (apart, as a take starts)."""
    return _synth(tmp_path_factory.mktemp("init2") / "s", 2)


@pytest.fixture(scope="module")
def bump(tmp_path_factory) -> Path:
    """The bump take's first frame: two people 0.7 m apart, one reaching towards the other."""
    return _synth(tmp_path_factory.mktemp("initb") / "s", 2, motion="bump")


def turned(scene, angle: float):
    """The scene seen by its rig turned by ``angle`` about world +z, and that rotation."""
    c, s = np.cos(angle), np.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return dataclasses.replace(scene, rig=CameraRig([dataclasses.replace(cam, R=cam.R @ Rz.T) for cam in scene.rig])), Rz


def test_floor_frames_are_right_handed():
    for up in ("+x", "-x", "+y", "-y", "+z", "-z"):
        f = floor_frame(up)
        np.testing.assert_allclose(np.cross(f.e1, f.e2), f.up, atol=1e-12)
        X = np.array([0.3, -1.2, 2.0])
        np.testing.assert_allclose(f.to_world(*f.to_floor(X)), X, atol=1e-12)


def test_hull_blobs_are_the_people(bump):
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    sc = stratapose.load_scene(bump, truth=True)
    with FrameReader(sc) as reader:
        sils = Silhouettes(sc, reader).masks(0)
    found = blobs(carve(sc.rig, sils, sc.up))
    truth = sc.groundtruth()[0]
    assert len(found) == 2
    for p in sc.people:
        pelvis = joints_array(truth, p.id)[0]
        d = min(np.linalg.norm(b.centre[:2] - pelvis[:2]) for b in found)
        assert d < 0.05, (p.id, d)
    for b in found:  # the hull stands about as tall as the people (it overestimates a little)
        assert 1.4 < b.height < 2.0


def test_the_hull_seen_by_a_camera_is_the_object_it_was_carved_from(bump):
    """A ball carved from its exact silhouettes and seen again by each camera covers the
    ball's silhouette (computed here by ray-ball distance, pixel by pixel, with OpenCV's
    undistortion, not the renderer): the reference IoU ``stratapose model`` prints."""
    import cv2

    from stratapose.body.silhouette import iou
    from stratapose.tracking.model_fit import hull_iou

    sc = stratapose.load_scene(bump, truth=False)
    centre = floor_frame(sc.up).to_world(0.3, -0.2, 1.0)
    radius = 0.25
    discs = []
    for cam in sc.rig:
        w, h = cam.size
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        uv = np.stack([u.ravel(), v.ravel()], axis=1)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), np.asarray(cam.K), np.asarray(cam.dist)).reshape(-1, 2)
        d = np.column_stack([xy, np.ones(len(xy))]) @ np.asarray(cam.R)  # world ray directions
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        c = centre - cam.centre
        dist = np.linalg.norm(c - (d @ c)[:, None] * d, axis=1)
        discs.append((dist < radius).reshape(h, w).astype(np.uint8))
    hull = carve(sc.rig, discs, sc.up, cell=0.02)
    for cam, disc in zip(sc.rig, discs):
        assert iou(hull.silhouette(cam), disc) > 0.85, cam.name
    ref = hull_iou(sc.rig, sc.up, {0: discs}, {}, {0: centre})
    assert len(ref) == len(sc.rig) and min(ref) > 0.85
    far = hull_iou(sc.rig, sc.up, {0: discs}, {}, {0: centre + 3.0 * floor_frame(sc.up).e1})
    assert max(far) == 0.0  # nothing of the hull within a metre of a point 3 m away


def test_blobs_are_matched_by_height_and_a_missing_person_is_named():
    def blob(h):
        return Blob(np.zeros(3), np.zeros(2), h, 0.1)

    found = [blob(1.82), blob(1.55), blob(1.70)]
    got = match_blobs([("ann", 1.58), ("bo", 1.84), ("cy", 1.69)], found)
    assert {k: v.height for k, v in got.items()} == {"ann": 1.55, "bo": 1.82, "cy": 1.70}
    with pytest.raises(InputError, match=r"found 1 people .* for 2 in scene.toml; not found: ann"):
        match_blobs([("ann", 1.58), ("bo", 1.84)], [blob(1.8)])


def test_blobs_are_matched_by_colour_when_people_have_colour_models(two, tmp_path):
    """With colour models (written by a first tracked take), the clothes pick each person's
    blob even when the person files' heights point the other way. Which blob is whose is
    judged here from the truth; the matching never sees it."""
    import shutil

    from stratapose.colour.hsv import to_hsv
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes
    from stratapose.tracking.blob_colour import blob_signatures, colour_costs, load_signature

    scene = tmp_path / "s"
    shutil.copytree(two, scene)
    assert main(["track", str(scene), "-o", str(tmp_path / "o"), "--frames", "0:1", "--particles", "50",
                 "--save-colour", "--no-progress"]) == 0
    sc = stratapose.load_scene(scene, truth=True)
    with FrameReader(sc) as reader:
        images = reader.read(0)
        sils = Silhouettes(sc, reader).masks(0, images)
    hull = carve(sc.rig, sils, sc.up)
    found = blobs(hull)
    assert len(found) == 2
    truth = sc.groundtruth()[0]
    whose = {p.id: int(np.argmin([np.linalg.norm(b.centre[:2] - joints_array(truth, p.id)[0][:2]) for b in found]))
             for p in sc.people}
    assert sorted(whose.values()) == [0, 1]
    people = [load_signature(scene / "people" / f"{p.id}.colour.npz") for p in sc.people]
    assert all(p is not None and np.isfinite(p).all() for p in people)
    cost = colour_costs(people, blob_signatures(sc.rig, [to_hsv(im) for im in images], sils, hull, found))
    for i, p in enumerate(sc.people):  # each person's clothes are nearer their own blob's
        assert cost[i, whose[p.id]] + 0.1 < cost[i, 1 - whose[p.id]], cost
    # heights swapped between the person files: height alone picks the wrong blobs, colour the right ones
    h = [found[whose[p.id]].height for p in sc.people]
    swapped = [(p.id, h[1 - i]) for i, p in enumerate(sc.people)]
    assert abs(h[0] - h[1]) > 0.03
    by_height = match_blobs(swapped, found)
    assert all(by_height[p.id] is not found[whose[p.id]] for p in sc.people)
    by_colour = match_blobs(swapped, found, cost, weight=1.0)
    assert all(by_colour[p.id] is found[whose[p.id]] for p in sc.people)


def test_mirror_labels_swaps_left_and_right():
    j = np.arange(45.0).reshape(15, 3)
    m = mirror_labels(j)
    np.testing.assert_array_equal(mirror_labels(m), j)
    np.testing.assert_array_equal(m[0:3], j[0:3])  # pelvis, thorax, head
    np.testing.assert_array_equal(m[3], j[6])  # l_shoulder <- r_shoulder


@pytest.mark.parametrize("scene_name, angle", [("two", 4.0)])  # one person: the command's test below
def test_the_search_finds_the_start_pose(scene_name, angle, request):
    """Half the default particles and two thirds of the annealing steps (every stage of the
    search still runs; the defaults on every heading: the slow test below). Measured with
    seeds 1-3: at most 8.2 mm mean joint error per person (defaults: 6.3 mm)."""
    sc0 = stratapose.load_scene(request.getfixturevalue(scene_name), truth=True)
    truth = sc0.groundtruth()[0]
    sc, Rz = turned(sc0, angle)
    settings = dataclasses.replace(InitSettings(), particles=300, iterations=20)
    result = search_start_pose(sc, stratapose.load_config(), seed=1, settings=settings)
    for p in sc.people:
        err = np.linalg.norm(joints_array(result.frame_object, p.id) - joints_array(truth, p.id) @ Rz.T, axis=1)
        assert err.mean() < 0.05, (p.id, np.round(1000 * err))
    assert set(result.matched) == {p.id for p in sc.people}


@pytest.fixture(scope="module")
def four(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("init4") / "s"
    assert main(["synth", str(folder), "--people", "4", "--motion", "walk", "--num-frames", "2", "--no-progress"]) == 0
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", ["one", "two", "four"])
def test_the_search_finds_every_heading(scene_name, request):
    sc0 = stratapose.load_scene(request.getfixturevalue(scene_name), truth=True)
    truth = sc0.groundtruth()[0]
    worst = []
    for k in range(8):
        sc, Rz = turned(sc0, 2 * np.pi * k / 8)
        result = search_start_pose(sc, stratapose.load_config(), seed=k, settings=InitSettings())
        worst.append(max(np.linalg.norm(joints_array(result.frame_object, p.id) - joints_array(truth, p.id) @ Rz.T,
                                        axis=1).mean() for p in sc.people))
    assert max(worst) < 0.05, np.round(1000 * np.array(worst))


def test_init_command_writes_init_json_and_a_sheet_from_a_scene_without_them(one, tmp_path):
    import json
    import shutil

    import cv2

    scene = tmp_path / "s"
    shutil.copytree(one, scene)
    truth = json.loads((scene / "groundtruth.jsonl").read_text().splitlines()[0])
    (scene / "init.json").unlink()
    (scene / "groundtruth.jsonl").unlink()
    assert main(["init", str(scene), "--seed", "2", "--particles", "300"]) == 0
    found = json.loads((scene / "init.json").read_text())
    err = np.linalg.norm(joints_array(found, "alice") - joints_array(truth, "alice"), axis=1)
    assert err.mean() < 0.05, np.round(1000 * err)
    sheet = cv2.imread(str(scene / "init-sheet.png"))
    assert sheet is not None and sheet.shape[0] > 100
    assert main(["track", str(scene), "-o", str(tmp_path / "o"), "--particles", "30", "--backend", "numpy",
                 "--no-progress"]) == 0  # the scene now tracks
    assert main(["init", str(scene)]) == 2  # init.json exists: --force needed
    # a person of scene.toml that is not in the silhouettes is named
    toml = (scene / "scene.toml").read_text()
    (scene / "people" / "zed.toml").write_text('format_version = 1\nid = "zed"\nheight = 1.9\n')
    (scene / "scene.toml").write_text(toml + '\n[[people]]\nid = "zed"\nmodel = "people/zed.toml"\n')
    (scene / "init.json").unlink()
    assert main(["init", str(scene)]) == 2
