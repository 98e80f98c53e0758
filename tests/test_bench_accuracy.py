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


def _views_brute(scene):
    """Per frame, the fewest cameras (over the people) seeing all of a person's joints: cv2.projectPoints."""
    import tomllib

    import cv2

    cal = tomllib.loads((scene / "calibration.toml").read_text())
    cams = [v for k, v in cal.items() if k.startswith("cam_")]
    out = []
    for line in (scene / "groundtruth.jsonl").read_text().splitlines():
        least = len(cams)
        for person in json.loads(line)["people"].values():
            X = np.array(list(person["joints"].values()))
            n = 0
            for c in cams:
                R, _ = cv2.Rodrigues(np.array(c["rotation"]))
                z = (X @ R.T + np.array(c["translation"]))[:, 2]
                uv, _ = cv2.projectPoints(X, np.array(c["rotation"]), np.array(c["translation"]),
                                          np.array(c["matrix"]), np.array(c["distortions"]))
                uv = uv.reshape(-1, 2) + 0.5
                w, h = c["size"]
                n += bool(np.all((uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h) & (z > 0)))
            least = min(least, n)
        out.append(least)
    return np.array(out)


def test_longest_run_against_brute_force():
    from stratapose.bench.accuracy import longest_run

    rng = np.random.default_rng(3)
    for _ in range(200):
        m = rng.random(rng.integers(0, 15)) < rng.random()
        best = (0, 0)
        for s in range(len(m)):
            for e in range(s + 1, len(m) + 1):
                if m[s:e].all() and e - s > best[1]:
                    best = (s, e - s)
        assert longest_run(m) == best


def test_a_take_that_leaves_the_views_is_benchmarked_on_its_stretch_inside_them(tmp_path, capsys):
    from stratapose.bench.accuracy import MIN_VIEWS, views_per_frame

    takes = tmp_path / "takes"
    takes.mkdir()
    # a straight run along x at 10 m/s: 20 frames at 25 fps cover 7.6 m, out past the 4 m camera ring
    write_tiny_bvh(takes / "far.bvh", frames=240,
                   root_path=lambda t: np.stack([1000.0 * t, np.zeros_like(t), np.zeros_like(t)], -1))
    report_dir = tmp_path / "report"
    assert main(["bench", "accuracy", str(takes), "--seeds", "1", "--frames", "20", "--particles", "30",
                 "-o", str(report_dir), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["cases"]
    scenes = {json.loads((s / "bench.json").read_text())["start_frame"]: s
              for s in (report_dir / "work" / "scenes").iterdir()}
    whole = _views_brute(scenes[0])
    assert len(whole) == 20 and whole.min() < MIN_VIEWS  # the take does leave the views
    inside = np.flatnonzero(whole >= MIN_VIEWS)
    assert 2 <= len(inside) < 20
    np.testing.assert_array_equal(views_per_frame(scenes[0]), whole)
    # the tracked scene starts inside the first window and every frame of it is seen by enough cameras
    assert row["start_frame"] >= inside[0] and row["start_frame"] + row["frames"] <= inside[-1] + 1
    used = scenes[row["start_frame"]]
    assert (_views_brute(used) >= MIN_VIEWS).all() and len(_views_brute(used)) == row["frames"]
    assert str(used) in row["seeds"][0]["out"] or used.name in row["seeds"][0]["out"]
    md = (report_dir / "accuracy.md").read_text()
    assert f"| far | 1 | {row['frames']} from {row['start_frame']} |" in md
