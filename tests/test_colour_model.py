"""The colour model: building from images and poses, the npz format, matching by points."""

from __future__ import annotations

import colorsys

import numpy as np

from stratapose.body.models.paper22 import Paper22
import pytest

from stratapose.body import kinematics
from stratapose.body import shapes
from stratapose.bench.fixtures import body_case
from stratapose.backends.colour_model import ColourModel, _mean_colour, build_colour_model, build_colour_models
from stratapose.errors import InputError
from stratapose.body.layout import PARTS


@pytest.fixture(scope="module")
def posed():
    case = body_case(1, cameras=3, particles=1, size=(201, 151), rng=np.random.default_rng(4), colour=False,
                     rings=False, odd_camera=False)
    person = case.persons[0]
    R, t = kinematics.segment_transforms(case.params[0], person)
    return case.rig, person, np.asarray(R), np.asarray(t)


def _random_model(rng, n=50):
    seg = [np.full(n, s, np.int8) for s in (0, 1, 4, 7, 10)]
    pts = [rng.normal(0, 0.1, (n, 3)).astype(np.float32) for _ in PARTS]
    hsv = [np.column_stack([rng.uniform(0, 360, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)]).astype(np.float32)
           for _ in PARTS]
    hsv[0][::7] = np.nan
    return ColourModel(tuple(seg), tuple(pts), tuple(hsv))


def test_save_load_round_trip(tmp_path):
    m = _random_model(np.random.default_rng(0))
    path = m.save(tmp_path / "alice.colour.npz")
    data = np.load(path)
    assert set(data.files) == {"format_version"} | {f"{p}_{k}" for p in PARTS for k in ("segment", "points", "hsv")}
    back = ColourModel.load(path)
    for k in range(5):
        np.testing.assert_array_equal(back.segment[k], m.segment[k])
        np.testing.assert_array_equal(back.points[k], m.points[k])
        np.testing.assert_array_equal(back.hsv[k], m.hsv[k])  # NaN compare equal here


def test_load_reports_problems(tmp_path):
    m = _random_model(np.random.default_rng(1))
    path = m.save(tmp_path / "a.colour.npz")
    arrays = dict(np.load(path))
    bad = dict(arrays)
    del bad["l_arm_hsv"]
    bad["extra"] = np.zeros(1)
    np.savez(tmp_path / "b.colour.npz", **bad)
    with pytest.raises(InputError, match=r"b.colour.npz: missing key 'l_arm_hsv'(.|\n)*unknown key 'extra'"):
        ColourModel.load(tmp_path / "b.colour.npz")
    bad = dict(arrays)
    bad["torso_points"] = bad["torso_points"].astype(np.float64)
    np.savez(tmp_path / "c.colour.npz", **bad)
    with pytest.raises(InputError, match="c.colour.npz: part 'torso'.*float32"):
        ColourModel.load(tmp_path / "c.colour.npz")
    bad = dict(arrays)
    bad["r_leg_hsv"] = bad["r_leg_hsv"].copy()
    bad["r_leg_hsv"][0, 0] = 400.0
    np.savez(tmp_path / "d.colour.npz", **bad)
    with pytest.raises(InputError, match="d.colour.npz: part 'r_leg'.*hue"):
        ColourModel.load(tmp_path / "d.colour.npz")
    (tmp_path / "e.colour.npz").write_text("not a zip")
    with pytest.raises(InputError, match="e.colour.npz: cannot read"):
        ColourModel.load(tmp_path / "e.colour.npz")


def test_matching_is_by_points_not_index():
    rng = np.random.default_rng(2)
    m = _random_model(rng)
    grid = []
    expected = []
    for k in range(5):
        order = rng.permutation(len(m.points[k]))
        pts = m.points[k][order].astype(np.float64)
        extra = np.array([[5.0, 5.0, 5.0]])  # a grid point the model does not have
        grid.append(type("S", (), {"points": np.vstack([pts, extra]),
                                   "segment": np.r_[m.segment[k][order], m.segment[k][0]]})())
        expected.append(np.vstack([m.hsv[k][order], [[np.nan] * 3]]))
    for got, want in zip(m.on_grid(grid), expected):
        np.testing.assert_array_equal(got, want)


def test_hue_is_averaged_on_the_circle():
    S = np.array([[[350.0, 0.8, 0.6], [10.0, 0.8, 0.6], [350.0, 0.8, 0.6], [10.0, 0.8, 0.6]]])
    W = np.ones((1, 4))
    h, s, v = _mean_colour(S, W, 1.0)[0]
    assert min(h, 360.0 - h) < 1e-3  # 0 degrees, not the arithmetic 180
    assert s == pytest.approx(0.8) and v == pytest.approx(0.6)


def test_uniform_images_give_their_colour(posed):
    rig, person, R, t = posed
    bgr = (40, 90, 200)
    images = [np.full((c.size[1], c.size[0], 3), bgr, np.uint8) for c in rig]
    grid = shapes.surface_grid(person)
    m = build_colour_model(rig, images, grid, R, t)
    h, s, v = colorsys.rgb_to_hsv(bgr[2] / 255, bgr[1] / 255, bgr[0] / 255)
    for k in range(5):
        c = m.hsv[k]
        ok = np.all(np.isfinite(c), 1)
        assert ok.mean() > 0.5  # most points face some camera
        np.testing.assert_allclose(c[ok], np.tile([h * 360, s, v], (ok.sum(), 1)), atol=1e-3)
        # a point that faces no camera has no colour
        g = grid[k].segment.astype(int)
        X = np.einsum("mij,mj->mi", R[g], grid[k].points) + t[g]
        N = np.einsum("mij,mj->mi", R[g], grid[k].normals)
        facing_any = np.zeros(len(X), bool)
        for cam in rig:
            facing_any |= (N * (X - cam.centre)).sum(1) < 0
        assert not ok[~facing_any].any()


def test_hidden_and_noisy_points_get_no_colour(posed):
    rig, person, R, t = posed
    grid = shapes.surface_grid(person)
    images = [np.full((c.size[1], c.size[0], 3), (40, 90, 200), np.uint8) for c in rig]
    wall = [np.full((c.size[1], c.size[0]), 0.5, np.float32) for c in rig]  # something in front everywhere
    m = build_colour_model(rig, images, grid, R, t, zbuffers=wall)
    assert all(np.isnan(c).all() for c in m.hsv)
    rng = np.random.default_rng(3)
    noisy = [rng.integers(0, 256, (c.size[1], c.size[0], 3), dtype=np.uint8) for c in rig]
    m = build_colour_model(rig, noisy, grid, R, t)
    assert all(np.isnan(c).all() for c in m.hsv)
    with pytest.raises(InputError, match="expected 3 images"):
        build_colour_model(rig, noisy[:2], grid, R, t)
    with pytest.raises(InputError, match="window"):
        build_colour_model(rig, noisy, grid, R, t, window=2)


def test_synth_clothing_colours(tmp_path):
    """On a rendered scene the model finds the palette: a red shirt, dark trousers."""
    from stratapose.cli import main
    from stratapose.scene.reader import FrameReader
    from stratapose.body.kinematics import segment_transforms_from_joints
    from stratapose.scene.load import load_scene
    from stratapose.synth.render import PALETTES

    out = tmp_path / "walk"
    assert main(["synth", str(out), "--people", "1", "--num-frames", "1", "--motion", "walk", "--no-progress"]) == 0
    scene = load_scene(out)
    images = FrameReader(scene).read(scene.init_frame)
    person = scene.people[0].person
    pose = segment_transforms_from_joints(scene.init_joints()[0], person)
    m = build_colour_models(scene.rig, images, [Paper22(person)], [pose])[0]
    shirt_bgr, _, trousers_bgr = PALETTES[0][:3]
    sh, ss, sv = colorsys.rgb_to_hsv(shirt_bgr[2], shirt_bgr[1], shirt_bgr[0])
    torso = m.hsv[0][np.all(np.isfinite(m.hsv[0]), 1)]
    saturated = torso[torso[:, 1] > 0.5]
    assert len(saturated) >= 20
    d = np.abs((saturated[:, 0] - sh * 360 + 180) % 360 - 180)
    assert np.median(d) < 10.0
    legs = np.vstack([c[np.all(np.isfinite(c), 1)] for c in m.hsv[3:]])
    th, ts, tv = colorsys.rgb_to_hsv(trousers_bgr[2], trousers_bgr[1], trousers_bgr[0])
    assert len(legs) >= 20 and np.median(legs[:, 2]) < tv + 0.15
