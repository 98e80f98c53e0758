"""Contact sheets (`stratapose show`): cropped to the people, truth and tracked skeletons drawn
where cv2.projectPoints puts the joints, a legend. The tile views the sheet reports are checked
against the footage warped independently."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from take_helpers import COLOURS, near_colour, poses_line, project_cv, read_cameras, read_truth, synth_scene

FRAME = 2
SHIFT = np.array([0.15, 0.0, 0.0])     # the "tracked" pose: the truth moved 15 cm along world x


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    from stratapose.body.models.paper22 import Paper22
    from stratapose.scene.load import load_scene

    root = tmp_path_factory.mktemp("sheet")
    scene = synth_scene(root / "scene", people=2, frames=4, cameras=3)
    loaded = load_scene(scene)
    truth = read_truth(scene)
    tracked, people = {}, {}
    for p in loaded.people:
        body = Paper22(p.person)
        params = body.params_from_joints((truth[FRAME][p.id] + SHIFT)[None])[0]
        tracked[p.id] = body.joints(params[None])[0]
        people[p.id] = {"joints": tracked[p.id], "params": params, "confidence": [0.4] * 5,
                        "lost": ["r_arm"] if p.id == "alice" else []}
    (root / "out").mkdir()
    poses = root / "out" / "poses.jsonl"
    poses.write_text(poses_line(FRAME, people))
    return {"scene": scene, "loaded": loaded, "truth": truth, "tracked": tracked, "poses": poses,
            "cameras": read_cameras(scene), "root": root, "people": people}


def _tile_points(tile, cam, X):
    """Sheet pixels of world points: cv2.projectPoints, then the tile's reported view and origin."""
    uv = project_cv(cam, X)
    v = tile.view
    return np.stack([uv[:, 0] * v.sx + v.tx + tile.origin[0], uv[:, 1] * v.sy + v.ty + tile.origin[1]], axis=1)


def _inside(pts, tile):
    x0, y0 = tile.origin
    w, h = tile.view.size
    return (pts[:, 0] >= x0 + 3) & (pts[:, 0] < x0 + w - 3) & (pts[:, 1] >= y0 + 3) & (pts[:, 1] < y0 + h - 3)


def test_skeletons_on_projected_joints_and_views_honest(take):
    from stratapose.evaluation.show import frame_sheet

    fs = frame_sheet(take["loaded"], FRAME, take["poses"])
    sheet, img = fs.sheet, fs.image
    assert fs.truth and len(sheet.tiles) == 3
    for tile in sheet.tiles:
        cam = take["cameras"][tile.camera]
        for k, pid in enumerate(("alice", "bob")):
            pts = _tile_points(tile, cam, take["tracked"][pid])
            ok = _inside(pts, tile)
            assert ok.all()                                     # the crop keeps every joint in the tile
            assert near_colour(img, pts[ok], COLOURS[k], radius=1, tol=40).mean() >= 0.9
            true = _tile_points(tile, cam, take["truth"][FRAME][pid])
            white = near_colour(img, true, (255, 255, 255), radius=4, tol=60)
            assert white.mean() >= 0.8
        # the reported view describes the tile: the footage warped by it matches away from the drawings
        raw = cv2.imread(str(take["scene"] / "images" / tile.camera / f"{FRAME:06d}.jpg"))
        w, h = tile.view.size
        M = np.array([[tile.view.sx, 0, tile.view.tx], [0, tile.view.sy, tile.view.ty]])
        mine = cv2.warpAffine(raw, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=(32, 32, 32))
        x0, y0 = tile.origin
        part = img[y0:y0 + h, x0:x0 + w].astype(int)
        diff = np.abs(part - mine).max(axis=2)
        assert np.median(diff) <= 3 and np.mean(diff > 40) < 0.2


def test_crop_zooms_in(take):
    """One person: the cropped tile shows her much larger than the whole view."""
    from stratapose.evaluation.sheet import compose_sheet
    from stratapose.scene.reader import FrameReader

    scene = take["loaded"]
    truth = {"frame": FRAME, "people": {"alice": json.loads(
        (take["scene"] / "groundtruth.jsonl").read_text().splitlines()[FRAME])["people"]["alice"]}}
    with FrameReader(scene) as reader:
        images = reader.read(FRAME)
    persons = {p.id: p.person for p in scene.people}
    extents = {}
    for crop in (True, False):
        sheet = compose_sheet(images, list(scene.rig), truth=truth, persons=persons, crop=crop)
        ext = []
        for tile in sheet.tiles:
            pts = _tile_points(tile, take["cameras"][tile.camera], take["truth"][FRAME]["alice"])
            assert _inside(pts, tile).all()
            ext.append((pts[:, 1].max() - pts[:, 1].min()) / tile.view.size[1])
        extents[crop] = np.mean(ext)
    assert extents[True] > 0.55 and extents[True] > 1.5 * extents[False]


def test_legend(take):
    from stratapose.evaluation.show import frame_sheet
    from stratapose.render.style import FLAGGED_COLOUR

    fs = frame_sheet(take["loaded"], FRAME, take["poses"])
    top = fs.sheet.legend_top
    legend = fs.image[top:]
    assert 20 <= legend.shape[0] <= 80
    # swatches in both people's colours, the truth in white, the flagged colour, and text
    for colour in COLOURS + [(255, 255, 255), FLAGGED_COLOUR]:
        assert (np.abs(legend.astype(int) - colour).max(axis=2) < 10).sum() > 20, colour
    assert (legend != 32).any(axis=2).mean() > 0.05
    # only what the sheet shows: without poses, no tracked or flagged entry
    bare = frame_sheet(take["loaded"], FRAME)
    legend = bare.image[bare.sheet.legend_top:]
    assert (np.abs(legend.astype(int) - FLAGGED_COLOUR).max(axis=2) < 10).sum() == 0


def test_absent_person_not_drawn(take, tmp_path):
    from stratapose.evaluation.sheet import compose_sheet
    from stratapose.scene.reader import FrameReader

    scene = take["loaded"]
    people = dict(take["people"])
    people["bob"] = {"absent": True}
    line = json.loads(poses_line(FRAME, people))
    with FrameReader(scene) as reader:
        images = reader.read(FRAME)
    persons = {p.id: p.person for p in scene.people}
    sheet = compose_sheet(images, list(scene.rig), poses=line, persons=persons)
    tiles = sheet.image[: sheet.legend_top]
    yellow = np.linalg.norm(tiles.astype(float) - COLOURS[1], axis=-1) < 40
    green = np.linalg.norm(tiles.astype(float) - COLOURS[0], axis=-1) < 40
    assert yellow.sum() == 0 and green.sum() > 100
    # and through the command, a poses line with an absent person is accepted
    path = tmp_path / "poses.jsonl"
    path.write_text(json.dumps(line) + "\n")
    assert main(["show", str(take["scene"]), "--frame", str(FRAME), "--poses", str(path),
                 "-o", str(tmp_path / "s.png")]) == 0


def test_show_full_and_cropped_differ(take, tmp_path, capsys):
    a, b = tmp_path / "crop.png", tmp_path / "full.png"
    args = ["show", str(take["scene"]), "--frame", str(FRAME), "--poses", str(take["poses"])]
    assert main([*args, "-o", str(a)]) == 0
    assert main([*args, "-o", str(b), "--full"]) == 0
    x, y = cv2.imread(str(a)), cv2.imread(str(b))
    assert x.shape == y.shape and np.abs(x.astype(int) - y.astype(int)).max(axis=2).mean() > 10
    capsys.readouterr()


def test_pictures_use_the_dimensions_tracked_with(tmp_path):
    """A person file edited after the run does not change the model drawn: the body comes from
    the lengths and radii run.json recorded (compared here with the original file read with
    tomllib)."""
    import tomllib

    from stratapose.body.person import Person
    from stratapose.cli import main
    from stratapose.evaluation.show import run_body_models

    scene = synth_scene(tmp_path / "s", people=1, frames=2, cameras=2, size="160x120")
    out = tmp_path / "o"
    assert main(["track", str(scene), "-o", str(out), "--particles", "30", "--no-progress"]) == 0
    file = scene / "people" / "alice.toml"
    original = tomllib.loads(file.read_text())
    edited = Person.load(file)
    Person(id="alice", height=edited.height * 1.3, lengths={k: v * 1.3 for k, v in edited.lengths.items()},
           radii=edited.radii).save(file)
    body = run_body_models(out / "poses.jsonl", {"alice": Person.load(file)})["alice"]
    for k, v in original["lengths"].items():
        assert body.person.lengths[k] == pytest.approx(v, abs=1e-9), k
