"""Resume (conventions, "Tracker output"): kill `stratapose track` with SIGKILL after some
frames, `--resume`, and poses.jsonl is byte-identical to an uninterrupted run; run.json
records what each run tracked; a trailing incomplete line is dropped; a changed seed,
config, scene or backend is refused, naming the keys.

One 12-frame scene (3 cameras, 160x120, 40 particles, NumPy backend so that a frame takes
long enough to be interrupted) is tracked once without interruption (the reference; the
session's ``numpy_take`` of conftest.py, which tests/test_batch.py uses too) and once in a
subprocess killed after a few lines; every test works on a copy of the killed
output.
"""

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

from take_helpers import NUMPY_TAKE_ARGS, NUMPY_TAKE_FRAMES

N_FRAMES = NUMPY_TAKE_FRAMES  # 12
K_MIN = 6  # kill once at least this many lines are complete (6 frames left at most)
ARGS = list(NUMPY_TAKE_ARGS)  # 40 particles, NumPy backend


def count_lines(out: Path) -> int:
    try:
        return (out / "poses.jsonl").read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def checkpoint_frame(out: Path) -> int:
    with np.load(out / "checkpoint.npz") as z:
        return int(z["frame"])


def command(scene: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "stratapose", "track", str(scene), "-o", str(out), *ARGS, *extra]


def kill_after_lines(scene: Path, out: Path, timeout: float = 180.0) -> int:
    """Run track in a subprocess and SIGKILL it once K_MIN lines are complete.

    Returns the number of complete lines left, or N_FRAMES when the run finished first.
    """
    log = out.parent / (out.name + ".stderr")
    with open(log, "wb") as err:
        proc = subprocess.Popen(command(scene, out), stdout=subprocess.DEVNULL, stderr=err)
        try:
            deadline = time.monotonic() + timeout
            while True:
                if count_lines(out) >= K_MIN:
                    proc.send_signal(signal.SIGKILL)
                    break
                if proc.poll() is not None:
                    break
                if time.monotonic() > deadline:
                    proc.kill()
                    pytest.fail(f"no {K_MIN} lines within {timeout} s; stderr: {log.read_text()}")
                time.sleep(0.003)
        finally:
            proc.wait()
    if proc.returncode not in (0, -signal.SIGKILL):
        pytest.fail(f"track failed with {proc.returncode}: {log.read_text()}")
    return count_lines(out)


@pytest.fixture(scope="module")
def scene(numpy_take) -> Path:
    """The session's 12-frame take (conftest.py), tracked uninterrupted in ``scene.parent / "ref"``."""
    return numpy_take[0]


@pytest.fixture(scope="module")
def reference(numpy_take) -> bytes:
    data = (numpy_take[1] / "poses.jsonl").read_bytes()
    assert data.count(b"\n") == N_FRAMES
    return data


@pytest.fixture(scope="module")
def killed(scene) -> tuple[Path, int, int]:
    """(output folder, complete lines, checkpoint frame) of a run killed with SIGKILL,
    with at least K_MIN lines written and at least one frame left to track."""
    for attempt in range(3):
        out = scene.parent / f"killed{attempt}"
        n = kill_after_lines(scene, out)
        if n < N_FRAMES:
            break
    else:
        pytest.fail("the run finished three times before it could be killed")
    assert K_MIN <= n < N_FRAMES
    c = checkpoint_frame(out)
    # the checkpoint belongs to the last complete line, or to the one before it when the
    # kill fell between writing the line and saving the checkpoint
    assert c in (n - 1, n - 2), (n, c)
    return out, n, c


def copy_of(killed, folder: Path, name: str = "o") -> Path:
    dst = folder / name
    shutil.copytree(killed[0], dst)
    return dst


def runs_of(out: Path) -> list[dict]:
    return json.loads((out / "run.json").read_text())["runs"]


# ----------------------------------------------------------------------------------------
def test_killed_output_is_a_prefix_of_the_reference(killed, reference):
    out, n, _ = killed
    data = (out / "poses.jsonl").read_bytes()
    assert data.count(b"\n") == n and reference.startswith(data)


def test_killed_run_json_says_how_far_it_got(killed):
    out, n, c = killed
    runs = runs_of(out)
    assert len(runs) == 1
    # updated after every frame: at worst the kill fell between checkpoint and run.json
    assert runs[0]["frames_tracked"] in (c, c + 1)


@pytest.fixture(scope="module")
def resumed(scene, killed, tmp_path_factory) -> tuple[Path, str]:
    """A copy of the killed output resumed by a new process: (folder, its stderr)."""
    out = copy_of(killed, tmp_path_factory.mktemp("resumed"))
    done = subprocess.run(command(scene, out, "--resume"), capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode()
    return out, done.stderr.decode()


def test_sigkill_then_resume_is_byte_identical(killed, resumed, reference):
    out, stderr = resumed
    _, n, c = killed
    assert (out / "poses.jsonl").read_bytes() == reference
    runs = runs_of(out)
    assert len(runs) == 2
    # the resumed process loaded the checkpoint and tracked only the later frames
    assert runs[1]["frames_tracked"] == N_FRAMES - (c + 1)
    assert f"tracked {N_FRAMES - (c + 1)} frames" in stderr
    assert json.loads((out / "run.json").read_text())["complete"] is True


def test_run_json_counts_the_killed_runs_frames(killed, resumed):
    """Each run's frames_tracked counts the frames it contributed to poses.jsonl: the
    killed run up to its checkpoint, the resumed one the rest."""
    _, n, c = killed
    runs = runs_of(resumed[0])
    assert [r["frames_tracked"] for r in runs] == [c + 1, N_FRAMES - (c + 1)]


def test_trailing_incomplete_line_is_dropped(scene, killed, reference, tmp_path):
    """A kill while line c+1 was being written: the lines up to the checkpoint's, then half
    a line without its newline."""
    out = copy_of(killed, tmp_path)
    _, n, c = killed
    lines = reference.splitlines(keepends=True)
    nxt = lines[c + 1]
    (out / "poses.jsonl").write_bytes(b"".join(lines[:c + 1]) + nxt[: len(nxt) // 2])
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 0
    assert (out / "poses.jsonl").read_bytes() == reference
    assert runs_of(out)[-1]["frames_tracked"] == N_FRAMES - (c + 1)


def test_lines_newer_than_the_checkpoint_are_tracked_again(scene, killed, reference, tmp_path):
    """A kill between writing line c+1 and saving its checkpoint: the line is dropped and
    its frame tracked again from the checkpoint."""
    out = copy_of(killed, tmp_path)
    _, n, c = killed
    lines = reference.splitlines(keepends=True)
    (out / "poses.jsonl").write_bytes(b"".join(lines[:c + 2]))
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 0
    assert (out / "poses.jsonl").read_bytes() == reference
    assert runs_of(out)[-1]["frames_tracked"] == N_FRAMES - (c + 1)


@pytest.mark.parametrize("extra, keys", [
    (["--seed", "1"], ["seed"]),
    (["--particles", "41"], ["config"]),
    (["--seed", "2", "--particles", "41"], ["config", "seed"]),
    (["--preset", "paper"], ["config"]),
])
def test_resume_refuses_a_different_run_naming_the_keys(scene, killed, tmp_path, capsys, extra, keys):
    out = copy_of(killed, tmp_path)
    before = {f: (out / f).read_bytes() for f in ("poses.jsonl", "run.json", "checkpoint.npz")}
    argv = ["track", str(scene), "-o", str(out), *ARGS, *extra, "--resume"]
    assert main(argv) == 2
    msg = capsys.readouterr().err.replace(str(tmp_path), "<tmp>")
    for k in keys:
        assert k in msg, msg
    for other in {"seed", "config", "scene", "backend", "version"} - set(keys):
        assert other not in msg, msg
    assert "--resume" in msg
    assert {f: (out / f).read_bytes() for f in before} == before, "a refused resume must not touch OUT"


def test_resume_refuses_another_backend_or_scene(scene, killed, tmp_path, capsys):
    out = copy_of(killed, tmp_path)
    argv = ["track", str(scene), "-o", str(out), "--particles", "40", "--backend", "auto", "--no-progress",
            "--resume"]
    assert main(argv) == 2
    msg = capsys.readouterr().err.replace(str(tmp_path), "<tmp>")
    assert "backend" in msg and "seed" not in msg and "config" not in msg, msg
    other = tmp_path / "copy"
    shutil.copytree(scene, other)
    assert main(["track", str(other), "-o", str(out), *ARGS, "--resume"]) == 2
    msg = capsys.readouterr().err.replace(str(tmp_path), "<tmp>")
    assert "scene" in msg and "backend" not in msg, msg


def test_resume_needs_run_json_and_checkpoint(scene, killed, tmp_path, capsys):
    out = copy_of(killed, tmp_path)
    (out / "checkpoint.npz").unlink()
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 2
    assert "checkpoint" in capsys.readouterr().err
    (out / "run.json").unlink()
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 2
    assert "run.json" in capsys.readouterr().err


def test_resume_and_force_are_exclusive(scene, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["track", str(scene), "-o", str(tmp_path / "o"), *ARGS, "--resume", "--force"])
    assert exc.value.code == 2


def test_resume_of_a_finished_run_tracks_nothing(scene, reference, tmp_path):
    out = tmp_path / "o"
    shutil.copytree(scene.parent / "ref", out)  # the uninterrupted run's folder
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 0
    assert (out / "poses.jsonl").read_bytes() == reference
    assert runs_of(out)[-1]["frames_tracked"] == 0


# ---------------------------------------------------------------------------------------- issue 12
def _refused(scene, out, capsys, *extra) -> str:
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume", *extra]) == 2
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before, "a refused resume must not touch OUT"
    return capsys.readouterr().err


@pytest.mark.parametrize("cut, missing", [
    ("deleted", 0),      # poses.jsonl deleted, checkpoint kept
    ("first3", 3),       # cut to 3 lines
    ("gap", 2),          # frames 0, 1, then 3.. (frame 2 dropped)
])
def test_resume_refuses_a_gap_naming_the_first_missing_frame(scene, killed, reference, tmp_path, capsys, cut,
                                                             missing):
    out = copy_of(killed, tmp_path)
    _, n, c = killed
    lines = reference.splitlines(keepends=True)
    kept = {"deleted": [], "first3": lines[:3], "gap": lines[:2] + lines[3:c + 1]}[cut]
    (out / "poses.jsonl").write_bytes(b"".join(kept))
    err = _refused(scene, out, capsys)
    assert f"frame {missing} is missing" in err, err


def test_resume_refuses_an_unexpected_frame(scene, killed, reference, tmp_path, capsys):
    out = copy_of(killed, tmp_path)
    _, n, c = killed
    lines = reference.splitlines(keepends=True)
    (out / "poses.jsonl").write_bytes(b"".join(lines[:2] + [lines[1]] + lines[2:c + 1]))  # frame 1 twice
    err = _refused(scene, out, capsys)
    assert "line 3: unexpected frame 1" in err and "expected frame 2" in err, err


def _restore_after(path: Path):
    data, st = path.read_bytes(), path.stat()

    def restore() -> None:
        path.write_bytes(data)
        import os

        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    return restore


def test_resume_refuses_changed_inputs_naming_them(scene, killed, tmp_path, capsys):
    import os

    out = copy_of(killed, tmp_path)
    frame = sorted((scene / "images" / "cam00").iterdir())[3]
    person = scene / "people" / "alice.toml"
    restore_frame, restore_person = _restore_after(frame), _restore_after(person)
    try:
        os.utime(frame, ns=(frame.stat().st_atime_ns, frame.stat().st_mtime_ns + 10**9))
        err = _refused(scene, out, capsys)
        assert f"frame images/cam00/{frame.name}" in err and "modification time" in err, err
        restore_frame()
        person.write_text(person.read_text() + "\n# edited\n")
        err = _refused(scene, out, capsys)
        assert "people/alice.toml (content changed)" in err and "images/" not in err, err
    finally:
        restore_frame()
        restore_person()
    inputs = json.loads((out / "run.json").read_text())["inputs"]
    assert {"scene.toml", "calibration.toml", "init.json", "people/alice.toml"} <= set(inputs["files"])
    assert set(inputs["frames"]) == {"cam00", "cam01", "cam02"} and inputs["frames_by"] == "stat"


def test_verify_records_content_hashes_of_every_frame(scene, tmp_path):
    import hashlib

    out = tmp_path / "v"
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--frames", "0:1", "--verify"]) == 0
    detail = json.loads((out / "inputs.json").read_text())
    for cam in ("cam00", "cam01"):
        for f in range(2):
            rel = f"images/{cam}/{f:06d}.jpg"
            want = "sha256:" + hashlib.sha256((scene / rel).read_bytes()).hexdigest()
            assert detail["frames"][cam][rel] == want
    assert json.loads((out / "run.json").read_text())["inputs"]["frames_by"] == "content"


@pytest.mark.parametrize("how", ["plain", "resume"])
def test_a_run_killed_before_its_first_checkpoint_starts_over(scene, killed, reference, tmp_path, how):
    out = copy_of(killed, tmp_path)
    lines = reference.splitlines(keepends=True)
    (out / "checkpoint.npz").unlink()
    (out / "poses.jsonl").write_bytes(lines[0])  # killed between line 0 and its checkpoint
    extra = ["--resume"] if how == "resume" else []
    assert main(["track", str(scene), "-o", str(out), *ARGS, *extra]) == 0
    assert (out / "poses.jsonl").read_bytes() == reference
