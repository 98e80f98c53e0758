"""`stratapose bench accuracy` end to end on a tiny case: one BVH take written by the test,
a few frames, one seed, a small particle count. The table's figures must be those
`stratapose evaluate --json` gives on the same runs; a second call reuses the cache."""

from __future__ import annotations

import json

import numpy as np

from motion_helpers import write_tiny_bvh
from stratapose.cli import main


def test_bench_accuracy_figures_are_evaluates_and_cached(tmp_path, capsys):
    takes = tmp_path / "takes" / "sub"
    takes.mkdir(parents=True)
    write_tiny_bvh(takes / "tiny.bvh", frames=120)
    report_dir = tmp_path / "report"
    args = ["bench", "accuracy", str(tmp_path / "takes"), "--seeds", "1", "--frames", "4", "--particles", "40",
            "-o", str(report_dir), "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    (row,) = report["cases"]
    assert row["case"] == "tiny" and row["people"] == 1 and row["frames"] == 4 and not row["held_out"]
    (seed,) = row["seeds"]
    scene = next((report_dir / "work" / "scenes").iterdir())
    assert main(["evaluate", seed["out"], str(scene), "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)["people"]["alice"]
    assert row["mean_mm"] == seed["mean_mm"] == ev["mean_mm"]
    assert row["pck_50"] == ev["pck_50"]
    assert row["longest_lost_run"] == ev["longest_lost_run"]
    worst = max(ev["joints"], key=lambda j: ev["joints"][j])
    assert (row["worst_joint"], row["worst_joint_mm"]) == (worst, ev["joints"][worst])
    # the evaluation counts the tracked frames after the init frame (the scene has 4)
    truth = [json.loads(x) for x in (scene / "groundtruth.jsonl").read_text().splitlines()]
    assert len(truth) == 4
    md = (report_dir / "accuracy.md").read_text()
    assert f"| tiny | 1 | 4 | {ev['mean_mm']:.1f} | {worst} |" in md
    import cv2

    png = cv2.imread(str(report_dir / "accuracy.png"))
    assert png is not None and png.shape[2] == 3 and np.any(png != 255)
    # second call: scene and run reused (the run's files untouched)
    poses = report_dir / "work" / "runs" / scene.name / "seed0" / "poses.jsonl"
    stamp = poses.stat().st_mtime_ns
    assert main(args) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["cases"][0]["mean_mm"] == row["mean_mm"] and poses.stat().st_mtime_ns == stamp


def test_bench_accuracy_errors_name_the_flag(tmp_path, capsys):
    assert main(["bench", "accuracy", str(tmp_path / "none")]) == 2
    assert "not a folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["bench", "accuracy", str(tmp_path / "empty")]) == 2
    assert "no .bvh file" in capsys.readouterr().err
    assert main(["bench", "accuracy", str(tmp_path / "empty"), "--seeds", "0"]) == 2
    assert "--seeds must be at least 1" in capsys.readouterr().err
    assert main(["bench", "accuracy", str(tmp_path / "empty"), "--model-error", "x"]) == 2
    assert "--model-error" in capsys.readouterr().err


def test_plan_cases_mixes_are_the_documented_ones(tmp_path):
    from stratapose.bench.accuracy import HELD_OUT, plan_cases

    takes = [tmp_path / f"{name}.bvh" for name in ["a", "b", "c", "d", "e", "f", "g", HELD_OUT[3]]]
    takes.sort(key=lambda p: p.stem)
    cases = plan_cases(takes)
    names = [c.name for c in cases]
    n = len(takes)
    stems = [t.stem for t in takes]
    assert names[:n] == stems
    assert names[n:n + 3] == [f"{stems[i]}+{stems[i + n // 2]}" for i in range(3)]
    assert names[n + 3:] == [f"{stems[i]}+{stems[i + n // 3]}+{stems[i + 2 * (n // 3)]}" for i in range(2)]
    held = {c.name for c in cases if c.held_out}
    assert HELD_OUT[3] in held and all(HELD_OUT[3] in name for name in held)
