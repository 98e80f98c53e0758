"""Tracking accuracy on synthetic studio scenes (issue targets).

Full-size runs (150 frames, 500 / 1000 particles) are marked ``slow``; the
default suite runs short takes (a 20-frame walk; a 24-frame bump, whose crossing is always
at the middle of the take) whose thresholds are no looser than 1.5x the
full-size targets (walk 30 mm -> 45 mm, bump 50 mm -> 75 mm; with the mismatched
model of ``synth --model-error`` 45 -> 67.5 mm and 70 -> 105 mm). Each test also
checks that holding the init pose fixed fails its threshold, so passing says
something about the tracker.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from stratapose.cli import main
from stratapose.evaluation.report import evaluate_run
from stratapose.scene.frame_objects import joints_array
from stratapose.scene.load import load_scene


#: The issue's mismatched model: lengths off by 3 %, radii by 10 %, init joints with 2 cm noise.
MISMATCH = ("--model-error", "0.03,0.10,0.02")


def _synth(folder, people, motion, frames, *extra):
    args = ["synth", str(folder), "--people", str(people), "--motion", motion, "--num-frames", str(frames),
            "--no-progress", *extra]
    assert main(args) == 0
    return folder


def _track(scene, out, particles, *extra):
    assert main(["track", str(scene), "-o", str(out), "--particles", str(particles), "--no-progress", *extra]) == 0
    return evaluate_run(out, scene).to_json()


def _init_held_error_mm(scene_folder) -> float:
    """Mean joint error (mm) of holding init.json's joints for every later frame."""
    scene = load_scene(scene_folder)
    init = scene.init_joints()
    errs = []
    for obj in scene.groundtruth():
        if obj["frame"] == scene.init_frame:
            continue
        for i, pid in enumerate(scene.person_ids):
            truth = joints_array(obj, pid)
            ok = np.all(np.isfinite(truth), axis=1)
            errs.append(np.linalg.norm(init[i][ok] - truth[ok], axis=1))
    return 1000.0 * float(np.mean(np.concatenate(errs)))


def _check(result, limit_mm, lost_run_limit, scene):
    held = _init_held_error_mm(scene)
    assert held > limit_mm, f"holding the init pose gives {held:.1f} mm, not above the {limit_mm} mm threshold"
    worst = max(p["longest_lost_run"] for p in result["people"].values())
    msg = json.dumps(result["people"], indent=1)[:2000]
    assert result["overall_mm"] <= limit_mm, f"mean joint error {result['overall_mm']:.1f} mm > {limit_mm} mm\n{msg}"
    assert worst <= lost_run_limit, f"a part lost for {worst} consecutive frames (> {lost_run_limit})\n{msg}"


def test_walk_short(tmp_path):
    scene = _synth(tmp_path / "walk", 1, "walk", 20)
    result = _track(scene, tmp_path / "out", 500)
    _check(result, 45.0, 25, scene)


def test_bump_short(tmp_path):
    scene = _synth(tmp_path / "bump", 2, "bump", 24)
    result = _track(scene, tmp_path / "out", 500)
    _check(result, 75.0, 25, scene)


def test_mismatched_walk_short(tmp_path):
    scene = _synth(tmp_path / "walk", 1, "walk", 20, *MISMATCH)
    _check(_track(scene, tmp_path / "out", 500), 67.5, 25, scene)


def test_mismatched_bump_short(tmp_path):
    scene = _synth(tmp_path / "bump", 2, "bump", 24, *MISMATCH)
    _check(_track(scene, tmp_path / "out", 500), 105.0, 25, scene)


@pytest.mark.slow
def test_walk_full(tmp_path):
    scene = _synth(tmp_path / "walk", 1, "walk", 150)
    _check(_track(scene, tmp_path / "out", 500), 30.0, 25, scene)


@pytest.mark.slow
def test_bump_full(tmp_path):
    scene = _synth(tmp_path / "bump", 2, "bump", 150)
    _check(_track(scene, tmp_path / "out", 1000), 50.0, 25, scene)


@pytest.mark.slow
def test_mismatched_walk_full(tmp_path):
    scene = _synth(tmp_path / "walk", 1, "walk", 150, *MISMATCH)
    _check(_track(scene, tmp_path / "out", 500), 45.0, 25, scene)


@pytest.mark.slow
def test_mismatched_bump_full(tmp_path):
    scene = _synth(tmp_path / "bump", 2, "bump", 150, *MISMATCH)
    _check(_track(scene, tmp_path / "out", 1000), 70.0, 25, scene)
