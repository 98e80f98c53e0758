"""``tracker.body_model = "neck-25"`` end to end through the CLI: track (poses with 25
parameters and a head confidence), show and evaluate on its output, resume byte-identical to
an uninterrupted run, and (slow, real data) the issue's target on the Bandai bow take."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stratapose.cli import main

N_FRAMES = 10
K_MIN = 5
ARGS = ["--particles", "40", "--backend", "numpy", "--no-progress"]
CONFIG = '[tracker]\nbody_model = "neck-25"\n'


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    s = tmp_path_factory.mktemp("neck25") / "s"
    assert main(["synth", str(s), "--num-frames", str(N_FRAMES), "--cameras", "3", "--size", "160x120",
                 "--motion", "wave", "--no-progress"]) == 0
    return s


@pytest.fixture(scope="module")
def config(scene) -> Path:
    path = scene.parent / "neck25.toml"
    path.write_text(CONFIG, encoding="utf-8")
    return path


def track(scene: Path, out: Path, config: Path, *extra: str) -> list[str]:
    return ["track", str(scene), "-o", str(out), "--config", str(config), *ARGS, *extra]


@pytest.fixture(scope="module")
def reference(scene, config) -> Path:
    out = scene.parent / "ref"
    assert main(track(scene, out, config)) == 0
    return out


def test_poses_have_25_params_and_a_head_confidence(reference):
    lines = (reference / "poses.jsonl").read_text().splitlines()
    assert len(lines) == N_FRAMES
    for line in lines:
        (entry,) = json.loads(line)["people"].values()
        assert len(entry["params"]) == 25 and np.all(np.isfinite(entry["params"]))
        assert list(entry["confidence"]) == ["torso", "l_arm", "r_arm", "l_leg", "r_leg", "head"]
        assert 0.0 <= entry["confidence"]["head"] <= 1.0
        assert len(entry["joints"]) == 15
    run = json.loads((reference / "run.json").read_text())
    (body,) = run["bodies"].values()
    assert body["body_model"] == "neck-25" and body["parts"][-1] == "head" and len(body["params"]) == 25


def test_show_and_evaluate_read_a_neck25_run(scene, reference, tmp_path, capsys):
    sheet = tmp_path / "sheet.png"
    assert main(["show", str(scene), "--frame", "3", "--poses", str(reference / "poses.jsonl"),
                 "-o", str(sheet)]) == 0
    assert sheet.stat().st_size > 1000
    capsys.readouterr()
    assert main(["evaluate", str(reference), str(scene), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    (person,) = result["people"].values()
    assert person["mean_mm"] < 100.0 and set(person["joints"]) >= {"head", "thorax"}
    (extra,) = result["extra"]["people"].values()
    assert "head" in extra["tracker_flagged_lost"]


def test_show_refuses_paper22_params_for_a_neck25_run(scene, reference, tmp_path):
    """The sheet takes the model from run.json: 22 parameters do not fit neck-25."""
    out = tmp_path / "o"
    shutil.copytree(reference, out)
    lines = (out / "poses.jsonl").read_text().splitlines()
    obj = json.loads(lines[0])
    for entry in obj["people"].values():
        entry["params"] = entry["params"][:22]
    (out / "poses.jsonl").write_text(json.dumps(obj) + "\n")
    assert main(["show", str(scene), "--frame", str(obj["frame"]), "--poses", str(out / "poses.jsonl"),
                 "-o", str(tmp_path / "x.png")]) == 2


def test_show_falls_back_to_paper22_without_a_format_2_run_json(scene, tmp_path):
    out = tmp_path / "p22"
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--frames", "0:2"]) == 0
    run = json.loads((out / "run.json").read_text())
    for key in ("bodies", "plugins"):
        run.pop(key)
    run["format_version"] = 1
    (out / "run.json").write_text(json.dumps(run))
    assert main(["show", str(scene), "--frame", "1", "--poses", str(out / "poses.jsonl"),
                 "-o", str(tmp_path / "s.png")]) == 0


# -- resume ------------------------------------------------------------------------------------
def _lines(out: Path) -> int:
    try:
        return (out / "poses.jsonl").read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def _kill_after_lines(cmd: list[str], out: Path, timeout: float = 180.0) -> int:
    """Run ``cmd`` and SIGKILL it once K_MIN lines are complete; returns the lines left."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + timeout
        while proc.poll() is None:
            if _lines(out) >= K_MIN:
                proc.send_signal(signal.SIGKILL)
                break
            if time.monotonic() > deadline:
                proc.kill()
                pytest.fail(f"no {K_MIN} lines within {timeout} s")
            time.sleep(0.003)
    finally:
        proc.wait()
    if proc.returncode not in (0, -signal.SIGKILL):
        pytest.fail(f"track failed with {proc.returncode}: {proc.stderr.read().decode()}")
    return _lines(out)


def test_resume_is_byte_identical(scene, config, reference, tmp_path):
    cmd = [sys.executable, "-m", "stratapose", *track(scene, tmp_path / "k0", config)]
    for attempt in range(3):
        out = tmp_path / f"k{attempt}"
        cmd[cmd.index("-o") + 1] = str(out)
        n = _kill_after_lines(cmd, out)
        if n < N_FRAMES:
            break
    else:
        pytest.fail("the run finished three times before it could be killed")
    assert main(track(scene, out, config, "--resume")) == 0
    assert (out / "poses.jsonl").read_bytes() == (reference / "poses.jsonl").read_bytes()
    runs = json.loads((out / "run.json").read_text())["runs"]
    assert len(runs) == 2 and runs[1]["frames_tracked"] < N_FRAMES


def test_resume_refuses_another_body_model(scene, config, reference, tmp_path):
    out = tmp_path / "o"
    shutil.copytree(reference, out)
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 2  # the config differs


# -- the target on real data -----------------------------------------------------------
@pytest.mark.slow
@pytest.mark.realdata
def test_bow_head_error_halved(shared, tmp_path, capsys):
    """Bandai bow (the performer bows about 36 degrees and the head a further 24): neck-25's
    head joint error at most half of paper-22's, the other joints' mean no worse (medians over
    seeds 0, 1, 2)."""
    bvh = shared("motion", "bandai", "dataset-1_bow_normal_001.bvh")
    scene = tmp_path / "bow"
    assert main(["synth", str(scene), "--motion", str(bvh), "--fps", "30", "--num-frames", "138",
                 "--no-progress"]) == 0
    cfg = tmp_path / "n25.toml"
    cfg.write_text(CONFIG, encoding="utf-8")
    figures: dict[str, list[tuple[float, float]]] = {"paper-22": [], "neck-25": []}
    for model, extra in (("paper-22", []), ("neck-25", ["--config", str(cfg)])):
        for seed in (0, 1, 2):
            out = tmp_path / f"{model}-{seed}"
            assert main(["track", str(scene), "-o", str(out), "--seed", str(seed), "--no-progress", *extra]) == 0
            capsys.readouterr()
            assert main(["evaluate", str(out), str(scene), "--json"]) == 0
            (person,) = json.loads(capsys.readouterr().out)["people"].values()
            j = person["joints"]
            figures[model].append((j["head"], float(np.mean([v for k, v in j.items() if k != "head"]))))
    med = {m: np.median(np.array(v), axis=0) for m, v in figures.items()}
    msg = json.dumps(figures)
    assert med["neck-25"][0] <= 0.5 * med["paper-22"][0], msg
    assert med["neck-25"][1] <= med["paper-22"][1], msg
