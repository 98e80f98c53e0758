"""`stratapose track` on a tiny synthetic scene: output format (conventions, "Tracker
output"), run.json, determinism, flags and exit codes (conventions, "Command line"), and
what the tracker may not read.

The scene is made here with `stratapose synth` (6 frames, 3 cameras, 160x120) and tracked
with 40 particles; every check is on files and exit codes, not on accuracy.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from stratapose.body.layout import JOINTS, PARTS
from stratapose.scene.frame_objects import check_frame_object, read_frame_objects

N_FRAMES = 6
BASE = ["--particles", "40", "--no-progress"]
STAGES = ("decode", "segmentation", "maps", "kernels", "sampling", "output")
RUN_KEYS = ("format_version", "scene", "config", "seed", "backend", "device", "versions")


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("track")
    s = root / "s"
    assert main(["synth", str(s), "--num-frames", str(N_FRAMES), "--cameras", "3", "--size", "160x120",
                 "--no-progress"]) == 0
    return s


@pytest.fixture(scope="module")
def reference(scene) -> Path:
    out = scene.parent / "ref"
    assert main(["track", str(scene), "-o", str(out), *BASE]) == 0
    return out


def track(scene: Path, out: Path, *extra: str) -> int:
    return main(["track", str(scene), "-o", str(out), *BASE, *extra])


def lines_of(out: Path) -> list[str]:
    return (out / "poses.jsonl").read_text().splitlines(keepends=True)


def opencl_available(reference: Path) -> bool:
    return json.loads((reference / "run.json").read_text()).get("backend_used") == "opencl"


# ----------------------------------------------------------------------------------------
# poses.jsonl
# ----------------------------------------------------------------------------------------
def test_one_valid_frame_object_per_frame(scene, reference):
    lines = lines_of(reference)
    assert len(lines) == N_FRAMES
    assert all(ln.endswith("\n") for ln in lines)
    ids = ["alice"]
    for i, ln in enumerate(lines):
        obj = json.loads(ln)
        assert obj["frame"] == i
        # a line is valid init.json (every joint of every person) and truth input
        assert check_frame_object(obj, f"line {i + 1}", ids, complete=True) == []
        # numbers are written with Python's repr: re-serialising gives the same text
        assert json.dumps(obj) + "\n" == ln
        person = obj["people"]["alice"]
        params = person["params"]
        assert len(params) == 22 and all(isinstance(v, float) and math.isfinite(v) for v in params)
        assert list(person["joints"]) == list(JOINTS)
        assert all(len(v) == 3 and all(math.isfinite(c) for c in v) for v in person["joints"].values())
        conf = person["confidence"]
        assert list(conf) == list(PARTS)
        assert all(isinstance(v, float) and 0.0 <= v <= 1.0 for v in conf.values())
        lost = person["lost"]
        assert isinstance(lost, list)
        assert lost == [p for p in PARTS if p in lost], "lost parts in part order"
        assert set(lost) <= set(PARTS)
        if i <= 5:  # the default flag (relative rule) never flags the init frame and its warm-up
            assert lost == [], "no flag in the first flag_warmup (5) frames after the init frame"
    assert len(read_frame_objects(reference / "poses.jsonl", ids)) == N_FRAMES


def test_joints_are_the_body_of_the_params(scene, reference):
    """Independent geometry: torso frame from OpenCV's Rodrigues, bone lengths from the
    person file, end effectors in the torso frame (conventions, Body model)."""
    with open(scene / "people" / "alice.toml", "rb") as fh:
        lengths = tomllib.load(fh)["lengths"]
    for ln in lines_of(reference):
        person = json.loads(ln)["people"]["alice"]
        x = np.array(person["params"])
        J = {k: np.array(v) for k, v in person["joints"].items()}
        R, _ = cv2.Rodrigues(x[3:6].reshape(3, 1))
        np.testing.assert_allclose((J["pelvis"] + J["thorax"]) / 2, x[0:3], atol=1e-9)
        np.testing.assert_allclose(J["pelvis"], (J["l_hip"] + J["r_hip"]) / 2, atol=1e-9)
        np.testing.assert_allclose(J["thorax"], (J["l_shoulder"] + J["r_shoulder"]) / 2, atol=1e-9)
        y = (J["thorax"] - J["pelvis"]) / np.linalg.norm(J["thorax"] - J["pelvis"])
        np.testing.assert_allclose(R[:, 1], y, atol=1e-6)
        assert np.dot(R[:, 0], J["l_hip"] - J["r_hip"]) > 0, "+x towards the person's left"
        for side in "lr":
            for a, b, key in [("shoulder", "elbow", "upper_arm"), ("elbow", "wrist", "forearm"),
                              ("hip", "knee", "thigh"), ("knee", "ankle", "shin")]:
                d = np.linalg.norm(J[f"{side}_{a}"] - J[f"{side}_{b}"])
                assert d == pytest.approx(lengths[key], abs=1e-6), (side, key)
        for k, end in enumerate(["l_wrist", "r_wrist", "l_ankle", "r_ankle"]):
            np.testing.assert_allclose(R.T @ (J[end] - x[0:3]), x[6 + 4 * k:9 + 4 * k], atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(J["l_shoulder"] - J["r_shoulder"]), lengths["shoulder_width"],
                                   atol=1e-6)


# ----------------------------------------------------------------------------------------
# run.json
# ----------------------------------------------------------------------------------------
def test_run_json_records_the_run(scene, reference):
    run = json.loads((reference / "run.json").read_text())
    for key in RUN_KEYS:
        assert key in run, key
    assert run["format_version"] == 2
    assert run["bodies"]["alice"]["body_model"] == "paper-22" and len(run["bodies"]["alice"]["params"]) == 22
    assert run["plugins"]["body_models"]["paper-22"]["distribution"] == "stratapose"
    assert set(run["cue_timings_s"]) == set(run["config"]["tracker"]["cues"])
    assert Path(run["scene"]).resolve() == scene.resolve()
    assert run["seed"] == 0
    assert run["backend"] == "auto"
    assert isinstance(run["device"], str) and run["device"]
    assert isinstance(run["versions"], dict) and "stratapose" in run["versions"]
    cfg = run["config"]
    assert cfg["tracker"]["particles"] == 40
    assert cfg["tracker"]["cues"] == ["overlap", "edge-dt", "colour"]  # the default
    timings = run["timings_s"]
    assert set(STAGES) <= set(timings)
    assert all(isinstance(timings[s], (int, float)) and timings[s] >= 0 for s in STAGES)
    assert timings["kernels"] > 0
    assert run["runs"][-1]["frames_tracked"] == N_FRAMES


# ----------------------------------------------------------------------------------------
# determinism
# ----------------------------------------------------------------------------------------
def test_other_seed_differs(scene, reference, tmp_path):
    # "same seed, same bytes" is checked by the --force, --backend opencl and chroma tests,
    # each of which reproduces the reference run byte for byte
    assert track(scene, tmp_path / "b", "--seed", "1") == 0
    other = lines_of(tmp_path / "b")
    assert len(other) == N_FRAMES
    assert other != lines_of(reference)
    assert json.loads((tmp_path / "b" / "run.json").read_text())["seed"] == 1


def test_a_shorter_range_is_a_prefix_of_the_full_run(scene, reference, tmp_path):
    assert track(scene, tmp_path / "o", "--frames", "0:3") == 0
    assert lines_of(tmp_path / "o") == lines_of(reference)[:4]


# ----------------------------------------------------------------------------------------
# flags and exit codes
# ----------------------------------------------------------------------------------------
def test_existing_output_needs_resume_or_force(scene, reference, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "poses.jsonl").write_text("junk that must survive\n")
    assert track(scene, out) == 2
    err = capsys.readouterr().err
    assert "poses.jsonl" in err and "--force" in err and "--resume" in err
    assert (out / "poses.jsonl").read_text() == "junk that must survive\n"
    assert track(scene, out, "--force") == 0
    assert (out / "poses.jsonl").read_bytes() == (reference / "poses.jsonl").read_bytes()


@pytest.mark.parametrize("frames", ["1:4", "0:99", "3:1", "a:b", "0-4"])
def test_bad_frame_range_exits_2(scene, tmp_path, capsys, frames):
    assert track(scene, tmp_path / "o", "--frames", frames) == 2
    err = capsys.readouterr().err
    assert "--frames" in err and frames in err
    assert not (tmp_path / "o" / "poses.jsonl").exists()


def test_frame_range_must_start_at_the_init_frame(scene, tmp_path, capsys):
    assert track(scene, tmp_path / "o", "--frames", "1:4") == 2
    assert "init.json" in capsys.readouterr().err


def test_bad_config_key_exits_2_naming_the_file(scene, tmp_path, capsys):
    cfg = tmp_path / "tracker.toml"
    cfg.write_text("[tracker]\nparticels = 40\n")
    assert track(scene, tmp_path / "o", "--config", str(cfg)) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and "particels" in err
    assert not (tmp_path / "o" / "poses.jsonl").exists()


def test_config_file_is_used(scene, reference, tmp_path):
    cfg = tmp_path / "tracker.toml"
    cfg.write_text('[tracker]\ncues = ["overlap"]\nresampler = "multinomial"\n')
    assert track(scene, tmp_path / "o", "--config", str(cfg), "--frames", "0:2") == 0
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["config"]["tracker"]["resampler"] == "multinomial"
    assert run["config"]["tracker"]["cues"] == ["overlap"]
    lines = lines_of(tmp_path / "o")
    assert len(lines) == 3 and lines != lines_of(reference)[:3]


def test_backend_numpy(scene, tmp_path):
    assert track(scene, tmp_path / "o", "--backend", "numpy") == 0
    lines = lines_of(tmp_path / "o")
    assert [json.loads(ln)["frame"] for ln in lines] == list(range(N_FRAMES))
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["backend"] == "numpy" and run.get("backend_used") == "numpy"


def test_backend_opencl(scene, reference, tmp_path):
    if not opencl_available(reference):
        pytest.skip("no OpenCL device: --backend auto fell back to NumPy")
    assert track(scene, tmp_path / "o", "--backend", "opencl") == 0
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["backend"] == "opencl" and run.get("backend_used") == "opencl"
    # the same device and kernels as the auto run: the same bytes
    assert lines_of(tmp_path / "o") == lines_of(reference)


# ----------------------------------------------------------------------------------------
# what the tracker may not read (method = "chroma")
# ----------------------------------------------------------------------------------------
def test_chroma_scene_without_truth_and_masks_gives_the_same_bytes(scene, reference, tmp_path, monkeypatch):
    """The issue's test: delete groundtruth.jsonl and masks/ from a copy of a chroma scene;
    the output is byte-identical. A spy on cv2.imread also sees no mask being decoded."""
    assert tomllib.loads((scene / "scene.toml").read_text())["segmentation"]["method"] == "chroma"
    bare = tmp_path / "bare"
    shutil.copytree(scene, bare)
    (bare / "groundtruth.jsonl").unlink()
    shutil.rmtree(bare / "masks")
    seen: list[str] = []
    real = cv2.imread

    def spy(path, *args):
        seen.append(str(path))
        return real(path, *args)

    monkeypatch.setattr(cv2, "imread", spy)
    assert track(bare, tmp_path / "o") == 0
    assert (tmp_path / "o" / "poses.jsonl").read_bytes() == (reference / "poses.jsonl").read_bytes()
    assert any("images" in Path(p).parts for p in seen), "the spy should see the colour frames decoded"
    assert not [p for p in seen if "masks" in Path(p).parts]


_OPENED: list[str] = []
_RECORD: list[bool] = [False]


def _audit(event: str, args) -> None:  # installed once; inert unless _RECORD[0]
    if _RECORD[0] and event == "open" and isinstance(args[0], (str, Path)):
        _OPENED.append(str(args[0]))


def test_track_never_opens_groundtruth(scene, reference, tmp_path):
    if _audit not in getattr(sys, "_stratapose_audit", []):
        sys.addaudithook(_audit)
        sys._stratapose_audit = [_audit]
    _OPENED.clear()
    _RECORD[0] = True
    try:
        rc = track(scene, tmp_path / "o", "--frames", "0:1")
    finally:
        _RECORD[0] = False
    assert rc == 0
    assert any(p.endswith("init.json") for p in _OPENED), "the audit hook should see init.json being read"
    assert not [p for p in _OPENED if p.endswith("groundtruth.jsonl")]


def test_broken_truth_file_does_not_matter(scene, reference, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(scene, bad)
    (bad / "groundtruth.jsonl").write_text("this is not json\n")
    assert track(bad, tmp_path / "o") == 0
    assert (tmp_path / "o" / "poses.jsonl").read_bytes() == (reference / "poses.jsonl").read_bytes()


# ----------------------------------------------------------------------------------------
# more bad input, --log
# ----------------------------------------------------------------------------------------
def test_bad_particles_or_scene_exits_2(scene, tmp_path, capsys):
    assert main(["track", str(scene), "-o", str(tmp_path / "o"), "--particles", "1", "--no-progress"]) == 2
    assert "--particles" in capsys.readouterr().err
    missing = tmp_path / "no-such-scene"
    assert track(missing, tmp_path / "o") == 2
    assert str(missing) in capsys.readouterr().err


def test_unknown_device_is_an_error_naming_it(scene, reference, tmp_path, capsys):
    if not opencl_available(reference):
        pytest.skip("no OpenCL device")
    rc = track(scene, tmp_path / "o", "--backend", "opencl", "--device", "no-such-device-xyz")
    assert rc != 0
    assert "no-such-device-xyz" in capsys.readouterr().err
    assert not (tmp_path / "o" / "poses.jsonl").exists()


def _drop_file_handlers(path: Path) -> None:
    import logging

    for logger in (logging.getLogger(), logging.getLogger("stratapose")):  # clean up after a leak
        for h in list(logger.handlers):
            if isinstance(h, logging.FileHandler) and Path(h.baseFilename) == path.resolve():
                logger.removeHandler(h)
                h.close()


def test_log_file_gets_the_log(scene, tmp_path):
    log = tmp_path / "track.log"
    try:
        assert track(scene, tmp_path / "o", "--frames", "0:1", "--log", str(log)) == 0
    finally:
        _drop_file_handlers(log)
    assert "tracked 2 frames" in log.read_text()


def test_log_file_is_released_after_the_run(scene, tmp_path):
    log = tmp_path / "track.log"
    try:
        assert track(scene, tmp_path / "o1", "--frames", "0:1", "--log", str(log)) == 0
        first = log.read_text()
        assert track(scene, tmp_path / "o2", "--frames", "0:1") == 0
        assert log.read_text() == first, "a run without --log wrote to the previous run's log file"
    finally:
        _drop_file_handlers(log)
