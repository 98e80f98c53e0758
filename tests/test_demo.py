from __future__ import annotations

import json

from stratapose.cli import main


def test_demo_writes_scene_track_evaluation_and_sheet(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out), "--num-frames", "4", "--particles", "40", "--no-progress"]) == 0
    text = capsys.readouterr().out
    ev = json.loads((out / "evaluation.json").read_text())
    assert set(ev["people"]) == {"alice", "bob"}
    assert f"{ev['overall_mm']:.1f} mm" in text
    lines = (out / "track" / "poses.jsonl").read_text().splitlines()
    assert len(lines) == 4
    for name in ("sheet.png", "error.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for pid in ("alice", "bob"):
        assert (out / "bvh" / f"{pid}.bvh").read_text().startswith("HIERARCHY\nROOT pelvis")
    # a second run (a shorter one, so that the replacement shows) replaces its own previous
    # output; a foreign folder is refused
    assert main(["demo", "-o", str(out), "--num-frames", "2", "--particles", "10", "--no-progress"]) == 0
    assert len((out / "track" / "poses.jsonl").read_text().splitlines()) == 2
    assert len((out / "scene" / "groundtruth.jsonl").read_text().splitlines()) == 2
    assert sorted(p.name for p in (out / "scene" / "images" / "cam00").iterdir()) == ["000000.jpg", "000001.jpg"]
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "precious.txt").write_text("keep me")
    assert main(["demo", "-o", str(foreign), "--num-frames", "8", "--no-progress"]) == 2
    assert (foreign / "precious.txt").read_text() == "keep me"
