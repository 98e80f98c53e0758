"""``stratapose export`` on bad input: exit 2 with a message naming the flag or file, never a
traceback, nothing left behind; run.json's recorded dimensions win over person files edited
later; an older run.json without them needs --scene (and then warns)."""

from __future__ import annotations

import json
import shutil

import pytest

from export_helpers import tracked_take, with_absent
from stratapose.cli import main


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    return tracked_take(tmp_path_factory)


def fails(capsys, argv, *needles) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("stratapose export: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize("extra, needles", [
    (["--person", "carol"], ["--person carol", "alice, bob"]),
    (["--frames", "3:99"], ["--frames 3:99", "0 <= A <= B <= 7"]),
    (["--frames", "5:2"], ["--frames 5:2"]),
    (["--frames", "abc"], ["--frames must be A:B"]),
    (["--smooth", "0"], ["--smooth 0", "Nyquist"]),
    (["--smooth", "12.5"], ["--smooth 12.5", "12.5 Hz"]),
    (["--smooth", "-3"], ["--smooth -3"]),
])
def test_bad_flags_exit_2(take, tmp_path, capsys, extra, needles):
    _, out = take
    dest = tmp_path / "x"
    fails(capsys, ["export", str(out), "--format", "bvh", "-o", str(dest), *extra], *needles)
    assert not dest.exists() and not list(tmp_path.glob(".x.*"))  # nothing written, no temporary left


def test_existing_output_folder(take, tmp_path, capsys):
    _, out = take
    dest = tmp_path / "csv"
    dest.mkdir()
    (dest / "keep.txt").write_text("mine")
    fails(capsys, ["export", str(out), "--format", "csv", "-o", str(dest)], str(dest), "--force")
    assert sorted(p.name for p in dest.iterdir()) == ["keep.txt"]
    assert main(["export", str(out), "--format", "csv", "-o", str(dest), "--force"]) == 0
    assert sorted(p.name for p in dest.iterdir()) == ["export.json", "keep.txt", "poses.csv"]


@pytest.mark.parametrize("missing", ["poses.jsonl", "run.json"])
def test_missing_files(take, tmp_path, capsys, missing):
    _, out = take
    copy = shutil.copytree(out, tmp_path / "out")
    (copy / missing).unlink()
    fails(capsys, ["export", str(copy), "--format", "trc"], str(copy / missing), "missing")


def test_bad_poses_line(take, tmp_path, capsys):
    _, out = take
    copy = shutil.copytree(out, tmp_path / "out")
    lines = (copy / "poses.jsonl").read_text().splitlines()
    lines[2] = lines[2].replace('"l_knee"', '"l_kneee"')
    (copy / "poses.jsonl").write_text("\n".join(lines) + "\n")
    fails(capsys, ["export", str(copy), "--format", "c3d"], "frame 2", "people.alice.joints.l_knee")


def test_dimensions_come_from_run_json(take, tmp_path):
    """A person file edited after tracking changes nothing: the export uses run.json's lengths."""
    bvh = pytest.importorskip("bvh")
    scene, out = take
    copy = shutil.copytree(scene, tmp_path / "scene")
    (copy / "people" / "alice.toml").write_text('format_version = 1\nid = "alice"\nheight = 2.5\n')
    assert main(["export", str(out), "--format", "bvh", "--scene", str(copy), "-o", str(tmp_path / "b")]) == 0
    mocap = bvh.Bvh((tmp_path / "b" / "alice.bvh").read_text())
    thigh = json.loads((out / "run.json").read_text())["bodies"]["alice"]["lengths"]["thigh"]
    assert abs(mocap.joint_offset("l_knee")[1]) == pytest.approx(100 * thigh, abs=1e-5)


def test_older_run_json_needs_scene(take, tmp_path, capsys, caplog):
    """A run.json without bodies / scene_fps / scene_up (an older stratapose): an error naming
    --scene, and with --scene the person files are used, with a warning."""
    bvh = pytest.importorskip("bvh")
    scene, out = take
    copy = shutil.copytree(out, tmp_path / "out")
    run = json.loads((copy / "run.json").read_text())
    for key in ("bodies", "scene_fps", "scene_up"):
        run.pop(key)
    run["format_version"] = 1
    run["scene"] = str(tmp_path / "moved-away")
    (copy / "run.json").write_text(json.dumps(run))
    fails(capsys, ["export", str(copy), "--format", "bvh"], str(copy / "run.json"), "--scene")
    run["scene"] = str(scene)
    (copy / "run.json").write_text(json.dumps(run))
    fails(capsys, ["export", str(copy), "--format", "bvh"], "bodies", "--scene SCENE")
    with caplog.at_level("WARNING", logger="stratapose.export"):
        assert main(["export", str(copy), "--format", "bvh", "--scene", str(scene)]) == 0
    assert "person files" in caplog.text and "alice.toml" in caplog.text
    mocap = bvh.Bvh((copy / "bvh" / "alice.bvh").read_text())
    assert float(next(mocap.root.filter("Frame")).value[2]) == pytest.approx(1 / 25.0)


def test_run_json_records_scene_frame(take):
    scene, out = take
    run = json.loads((out / "run.json").read_text())
    assert run["scene_fps"] == 25.0 and run["scene_up"] == "+z"
    assert set(run["bodies"]["bob"]) >= {"body_model", "params", "height", "lengths", "radii"}


def test_person_absent_throughout_has_no_bvh(take, tmp_path, capsys):
    _, out = take
    gappy = with_absent(out, tmp_path / "out", {"bob": list(range(8))})
    fails(capsys, ["export", str(gappy), "--format", "bvh", "-o", str(tmp_path / "b")], "bob is absent in every")
    assert main(["export", str(gappy), "--format", "bvh", "--person", "alice", "-o", str(tmp_path / "b")]) == 0
