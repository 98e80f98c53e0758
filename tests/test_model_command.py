"""`stratapose model`: the person's dimensions fitted to the silhouettes.

Fast: a tiny synthetic take whose person file is 12 % too long (``--model-error``); the
command runs end to end (one round, a coarse search) and the silhouette IoU improves; the
outputs and the refusals. Slow (``-m slow``): on BVH takes (one Bandai, one CMU) with
height-only person files, tracking with the fitted file comes close to tracking with the
true one (docs/model.md, Measured). The fit never reads groundtruth.jsonl; the tests compare
with the truth afterwards.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from stratapose.body.person import Person
from stratapose.cli import main
from stratapose.tracking.model_fit import apply_factors, rebuild_joints


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    s = tmp_path_factory.mktemp("model") / "s"
    assert main(["synth", str(s), "--num-frames", "12", "--cameras", "3", "--size", "160x120", "--model-error",
                 "0.12,0,0", "--no-progress"]) == 0
    return s


def _ious(text: str) -> tuple[float, float]:
    m = re.search(r"mean: ([0-9.]+) -> ([0-9.]+)", text)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def test_model_end_to_end(scene, capsys):
    assert main(["model", str(scene), "--rounds", "1", "--particles", "40", "--steps", "0.1,0.05"]) == 0
    out = capsys.readouterr().out
    before, after = _ious(out)
    assert after > before + 0.02, out
    assert len(re.findall(r"cam0\d: [0-9.]+ -> [0-9.]+", out)) == 3
    fitted = Person.load(scene / "people" / "alice.fitted.toml")
    assert fitted.id == "alice"
    assert (scene / "people" / "alice.fitted.colour.npz").is_file()
    assert not (scene / "people" / "alice.colour.npz").exists()  # the scene is unchanged
    # a second run refuses to write over the first one's output
    assert main(["model", str(scene), "--rounds", "1"]) == 2
    assert "exists" in capsys.readouterr().err


def test_model_needs_init(tmp_path, capsys):
    s = tmp_path / "s"
    assert main(["synth", str(s), "--num-frames", "2", "--cameras", "2", "--size", "64x48", "--no-init",
                 "--no-progress"]) == 0
    assert main(["model", str(s)]) == 2
    err = capsys.readouterr().err
    assert "init.json" in err and "stratapose init" in err


def test_model_bad_flags(scene, tmp_path, capsys):
    out = ["-o", str(tmp_path / "x.toml")]
    assert main(["model", str(scene), "--person", "zoe", *out]) == 2
    assert "--person" in capsys.readouterr().err
    assert main(["model", str(scene), "--steps", "0.7", *out]) == 2
    assert "--steps" in capsys.readouterr().err
    assert main(["model", str(scene), "--frame", "999", *out]) == 2
    assert "--frame" in capsys.readouterr().err
    assert main(["model", str(scene), "-o", str(scene / "people" / "alice.toml")]) == 2
    assert "--force" in capsys.readouterr().err


def test_rebuild_joints_keeps_directions():
    p = Person.from_height("a", 1.7)
    q = apply_factors(p, {"arm": 0.8, "torso": 1.1, "shoulder_width": 0.9})
    from stratapose.body.kinematics import forward

    rng = np.random.default_rng(3)
    x = np.zeros(22)
    x[0:3] = [0.2, -0.1, 1.0]
    x[3:6] = rng.normal(0, 0.3, 3)
    j = forward(x, p)
    k = rebuild_joints(j, q)
    assert np.allclose(k[0], j[0])
    assert np.linalg.norm(k[5] - k[4]) == pytest.approx(q.lengths["forearm"])  # l_elbow -> l_wrist
    d_old = (j[5] - j[4]) / np.linalg.norm(j[5] - j[4])
    d_new = (k[5] - k[4]) / np.linalg.norm(k[5] - k[4])
    assert np.allclose(d_old, d_new)


def _error(scene: Path, out: Path) -> float:
    """The median over seeds 0-2 of the mean joint error of tracking ``scene`` (the issue's
    measure: a single seed varies by several mm)."""
    from stratapose.evaluation.report import evaluate_run
    errors = []
    for seed in (0, 1, 2):
        assert main(["track", str(scene), "-o", str(out), "--seed", str(seed), "--no-progress", "--force"]) == 0
        errors.append(evaluate_run(out, scene).overall_mm)
    return float(np.median(errors))


@pytest.mark.slow
@pytest.mark.parametrize("take", [("motion", "bandai", "dataset-1_walk_normal_001.bvh"),
                                  ("motion", "cmu", "131_01.bvh")])  # CMU: fails today (E_model 36.9 mm, target 33.0)
def test_model_tracks_like_the_true_file(take, shared, tmp_path, capsys):
    bvh = shared(*take)
    true, height = tmp_path / "true", tmp_path / "height"
    common = ["--motion", str(bvh), "--num-frames", "40", "--seed", "0", "--no-progress"]
    assert main(["synth", str(true), *common]) == 0
    assert main(["synth", str(height), *common, "--height-only"]) == 0
    fitted = tmp_path / "fitted"
    shutil.copytree(height, fitted)
    assert main(["model", str(fitted), "--force"]) == 0
    before, after = _ious(capsys.readouterr().out)
    assert after > before
    assert (fitted / "people" / "alice.toml.bak").is_file()
    e_true, e_height = _error(true, tmp_path / "o_true"), _error(height, tmp_path / "o_height")
    e_model = _error(fitted, tmp_path / "o_fitted")
    print(f"{take[-1]}: E_true {e_true:.1f} E_height {e_height:.1f} E_model {e_model:.1f} mm (medians of 3 seeds)")
    assert e_height - e_true >= 10.0
    assert e_model - e_true <= max(5.0, 0.25 * (e_height - e_true))
