"""The example third-party cue ``examples/stratapose-redness``, found through a real entry point.

No pip: a ``stratapose_redness-0.1.dist-info`` folder (METADATA + entry_points.txt) in
tmp_path and the example's source folder go on ``sys.path``, beside a deliberately
broken plugin whose module raises on import. The registry must list the cue with
its distribution and report the broken one; ``stratapose track`` must call the cue
once per frame (prepare_frame) and once per frame and layer (evaluate), and its
output must differ from a run without it. The cue's numbers are checked against a
brute-force computation with ``cv2.projectPoints``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.backends.compute import Compute
from stratapose.cli import main
from stratapose.plugin.context import CueContext, FrameData, ParticleBatch, check_cue_output
from stratapose.plugin.registry import load_registry

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "stratapose-redness"
DIST = "stratapose-redness"
BROKEN_DIST = "sp-broken-example"
MODULES = ("stratapose_redness", "sp_broken_example_mod")


@pytest.fixture
def plugins_on_path(tmp_path, monkeypatch, dist_info):
    """The example cue and a broken plugin, each discoverable through its own dist-info."""
    site = tmp_path / "site"
    site.mkdir()
    dist_info(site, DIST, "0.1", {"redness": "stratapose_redness"})
    dist_info(site, BROKEN_DIST, "0.1", {"kaputt": "sp_broken_example_mod"})
    (site / "sp_broken_example_mod.py").write_text("raise RuntimeError('deliberately broken plugin')\n")
    monkeypatch.syspath_prepend(str(EXAMPLE))
    monkeypatch.syspath_prepend(str(site))
    for mod in MODULES:
        sys.modules.pop(mod, None)
    yield site
    for mod in MODULES:
        sys.modules.pop(mod, None)


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("redness") / "s"
    assert main(["synth", str(folder), "--num-frames", "4", "--cameras", "3", "--size", "160x120",
                 "--no-progress"]) == 0
    return folder


def test_example_package_declares_the_entry_point():
    import tomllib

    meta = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
    assert meta["project"]["name"] == DIST
    assert meta["project"]["entry-points"]["stratapose"] == {"redness": "stratapose_redness"}
    assert {d.split(">")[0].split("=")[0].strip() for d in meta["project"]["dependencies"]} >= {"stratapose", "numpy"}
    assert (EXAMPLE / "README.md").is_file()


def test_registry_finds_the_example_and_reports_the_broken_plugin(plugins_on_path, capsys):
    reg = load_registry()
    rec = reg.cue("redness")
    assert rec.per_camera is True and rec.description
    row = [r for r in reg.rows() if r[0] == "cues" and r[1] == "redness"]
    assert row and row[0][2] == DIST
    assert len(reg.broken) == 1
    assert "kaputt" in reg.broken[0] and BROKEN_DIST in reg.broken[0] and "deliberately broken" in reg.broken[0]
    # the command shows the same
    assert main(["plugins", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {"name": "redness", "distribution": DIST, "plugin": "stratapose-redness:redness", "description": rec.description,
            "per_camera": True} in info["cues"]
    assert len(info["broken"]) == 1 and "kaputt" in info["broken"][0]


def _brute_force(rig, person, transforms, images, sils, parts, n_points, min_redness):
    """Per (particle, part, camera): loops over points, cv2.projectPoints, per-pixel tests."""
    from stratapose.body.shapes import surface_grid

    grids = surface_grid(person, n_points)
    N = transforms.shape[0]
    sums = np.zeros((N, len(parts), len(rig)))
    counts = np.zeros_like(sums)
    for i in range(N):
        T = transforms[i].astype(np.float64)
        for j, part in enumerate(parts):
            g = grids[part]
            for c, cam in enumerate(rig):
                R, t = cam.R, cam.t
                centre = -R.T @ t
                for p, nrm, s in zip(g.points, g.normals, g.segment):
                    Rs, ts = T[s, :9].reshape(3, 3), T[s, 9:]
                    X = Rs @ p + ts
                    if (R @ X + t)[2] <= 0 or float(np.dot(Rs @ nrm, centre - X)) <= 0:
                        continue
                    uv, _ = cv2.projectPoints(X[None], cam.rvec, t, cam.K, cam.dist)
                    pu, pv = uv[0, 0, 0] + 0.5, uv[0, 0, 1] + 0.5
                    w, h = cam.size
                    if not (0 <= pu < w and 0 <= pv < h):
                        continue
                    px = images[c][int(pv), int(pu)]
                    bad = sils[c][int(pv), int(pu)] == 0 or int(px[2]) - int(px[0]) < min_redness
                    counts[i, j, c] += 1
                    sums[i, j, c] += bad
    return sums, counts


def test_cue_matches_a_brute_force_count(scene, plugins_on_path):
    import stratapose_redness as sr

    from stratapose.scene.load import load_scene
    from stratapose.plugins.body_models import Paper22

    sc = load_scene(scene)
    person = sc.people[0].person
    body = Paper22(person)
    rng = np.random.default_rng(7)
    base = body.inverse(sc.init_joints()[0])
    params = base[None] + rng.normal(0, 0.05, (3, 22))
    params[:, 0:3] += rng.normal(0, 0.3, (3, 3))  # some points leave some images
    transforms = np.ascontiguousarray(body.transforms(params)[None], np.float32)
    rig = sc.rig
    # multiples of 10, so that R - B == min_redness (the boundary) is common
    images = [(10 * rng.integers(0, 26, (cam.size[1], cam.size[0], 3))).astype(np.uint8) for cam in rig]
    sils = [(rng.random((cam.size[1], cam.size[0])) < 0.7).astype(np.uint8) for cam in rig]
    ctx = CueContext(rig=rig, bodies=(body,), person_ids=(sc.people[0].id,), fps=sc.fps, cue_names=("redness",),
                     compute=Compute("numpy", "cpu (numpy)"))
    cue = sr.make_redness(ctx, {"points_per_part": 16, "min_redness": -20})
    cue.prepare_frame(FrameData(0, images, sils, None))
    for layer, parts in ((0, (0,)), (1, (1, 2, 3, 4))):
        batch = ParticleBatch(layer, parts, params[None], transforms)
        sums, counts = cue.evaluate(batch)
        check_cue_output("redness", (sums, counts), batch, True, len(rig))
        want_s, want_c = _brute_force(rig, person, transforms[0], images, sils, parts, 16, -20)
        assert counts.sum() > 0 and 0 < sums.sum() < counts.sum()
        np.testing.assert_array_equal(counts[0], want_c)
        np.testing.assert_array_equal(sums[0], want_s)
    assert cue.prepared == [0] and cue.evaluated == [(0, 0), (0, 1)]


def test_cue_settings_are_checked(scene, plugins_on_path):
    import stratapose_redness as sr

    from stratapose.errors import InputError

    with pytest.raises(InputError, match=r"\[cue.redness\].*points_per_part"):
        sr.parse_settings({"points_per_part": 2})
    with pytest.raises(InputError, match=r"unknown keys \['min_red'\]"):
        sr.parse_settings({"min_red": 3})


def _track(scene: Path, out: Path, cues: list[str], extra: str = "") -> int:
    cfg = out.parent / f"{out.name}.toml"
    cfg.write_text(f"[tracker]\ncues = {json.dumps(cues)}\n{extra}")
    return main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--particles", "40",
                 "--no-progress", "--backend", "numpy"])


def test_track_calls_the_plugin_once_per_frame_and_layer(scene, plugins_on_path, tmp_path):
    import stratapose_redness as sr

    sr.INSTANCES.clear()
    assert _track(scene, tmp_path / "with", ["overlap", "edge-dt", "colour", "redness"]) == 0
    assert len(sr.INSTANCES) == 1
    cue = sr.INSTANCES[0]
    lines = (tmp_path / "with" / "poses.jsonl").read_text().splitlines()
    frames = [json.loads(line)["frame"] for line in lines]
    assert frames == [0, 1, 2, 3]
    assert cue.prepared == frames
    assert cue.evaluated == [(f, layer) for f in frames for layer in (0, 1)]

    assert _track(scene, tmp_path / "without", ["overlap", "edge-dt", "colour"]) == 0
    assert len(sr.INSTANCES) == 1  # not made when not named
    without = (tmp_path / "without" / "poses.jsonl").read_text().splitlines()
    assert len(without) == len(lines)
    params = [np.array(json.loads(line)["people"]["alice"]["params"]) for line in lines]
    params_without = [np.array(json.loads(line)["people"]["alice"]["params"]) for line in without]
    assert any(np.abs(a - b).max() > 1e-6 for a, b in zip(params, params_without))  # the poses, not only confidences

    # a broken plugin is skipped above, and fatal with strict_plugins
    assert _track(scene, tmp_path / "strict", ["overlap"], "strict_plugins = true\n") == 1



def test_bench_kernels_times_the_example_cue(plugins_on_path, capsys):
    """``stratapose bench kernels --cue redness``: the third-party cue through the registry, on
    the bench's backend and on the NumPy reference, in the bench's record format."""
    import stratapose_redness as sr

    sr.INSTANCES.clear()
    repeats = 2
    argv = ["bench", "kernels", "--cue", "redness", "--people", "1", "--cameras", "2", "--particles", "8",
            "--size", "160x120", "--repeats", str(repeats), "--reference-repeats", str(repeats), "--json"]
    assert main(argv) == 0
    records = json.loads(capsys.readouterr().out)
    fields = {"case", "cues", "backend", "people", "cameras", "particles", "width", "height", "points_per_part",
              "contour_points", "repeats", "median_ms", "p25_ms", "p75_ms", "evals_per_s", "lookups_per_s",
              "speedup_vs_numpy", "prepare_ms", "evaluate_ms", "pack_ms", "distribution"}
    assert records and all(set(r) == fields for r in records)
    assert {r["cues"] for r in records} == {"cue:redness"} and {r["case"] for r in records} == {"custom"}
    assert "numpy" in {r["backend"] for r in records}  # the reference, also when OpenCL is timed
    for r in records:
        assert r["distribution"] == DIST and r["cameras"] == 2 and r["particles"] == 8
        assert r["prepare_ms"] > 0 and r["evaluate_ms"] > 0 and r["p25_ms"] <= r["median_ms"] <= r["p75_ms"]
        assert r["lookups_per_s"] > 0 and r["speedup_vs_numpy"] > 0
    # one cue per backend; a warm-up and the repeats, each prepare_frame then both layers
    assert len(sr.INSTANCES) == len(records)
    for cue in sr.INSTANCES:
        assert cue.prepared == [0] * (repeats + 1)
        assert cue.evaluated == [(0, 0), (0, 1)] * (repeats + 1)
    assert main(["bench", "kernels", "--cue", "no-such-cue", "--repeats", "1"]) == 1
    assert "no cue named 'no-such-cue'" in capsys.readouterr().err
