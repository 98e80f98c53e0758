"""`stratapose batch` (issue 12): manifest schema, the local pool, skip / resume / retry, a worker
killed with SIGKILL mid-take, one bad take among good ones, and Dask (a LocalCluster, and a
real `dask scheduler` + `dask worker` on loopback).

The oracle of every take's poses.jsonl is a plain `stratapose track` of the same scene, seed
and particle count (byte-identical by the tracker's contract); summary.csv is read back with
the standard csv module.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stratapose.cli import main

N_FRAMES = 4
TRACK = ["--particles", "20", "--no-progress"]


def summary(out: Path) -> dict[str, dict]:
    with open(out / "summary.csv", newline="") as fh:
        return {row["take"]: row for row in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("batch")
    for name, seed in (("t1", 0), ("t2", 5)):
        assert main(["synth", str(root / name), "--num-frames", str(N_FRAMES), "--cameras", "2", "--size", "160x120",
                     "--seed", str(seed), "--no-progress"]) == 0
    return root


@pytest.fixture(scope="module")
def reference(takes) -> dict[tuple[str, int], bytes]:
    """poses.jsonl of plain `stratapose track` runs: (take, seed) -> bytes."""
    out = {}
    for name, seed in (("t1", 0), ("t2", 0), ("t2", 7)):
        o = takes / f"ref-{name}-{seed}"
        assert main(["track", str(takes / name), "-o", str(o), *TRACK, "--seed", str(seed)]) == 0
        out[(name, seed)] = (o / "poses.jsonl").read_bytes()
    return out


def write_manifest(path: Path, body: str) -> Path:
    path.write_text("format_version = 1\n" + body)
    return path


@pytest.mark.parametrize("body, wanted", [
    ('[[takes]]\nscene = "t1"\n[[takes]]\nscene = "t1"\n', ["take name 't1' is used twice"]),
    ('[[takes]]\nscene = "t1"\nseeds = 3\n', ["takes[0].seeds: unknown key"]),
    ('[[takes]]\nname = "x"\n', ["takes[0].scene"]),
    ('[[takes]]\nscene = "t1"\nseed = -2\n', ["takes[0].seed: expected an integer >= 0"]),
    ('[[takes]]\nscene = "t1"\nname = "a b"\n', ["takes[0].name", "'a b'"]),
    ("", ["takes: expected at least one [[takes]]"]),
])
def test_manifest_errors_name_the_file_and_key(takes, tmp_path, capsys, body, wanted):
    m = write_manifest(takes / f"m{abs(hash(body))}.toml", body)
    assert main(["batch", str(m), "-o", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(m) in err, err
    for w in wanted:
        assert w in err, err


def test_bad_flags_exit_2(takes, tmp_path, capsys):
    assert main(["batch", str(takes / "t1"), "-o", str(tmp_path / "o"), "--export", "bvh,fbx"]) == 2
    assert "--export bvh,fbx: unknown format fbx" in capsys.readouterr().err
    assert main(["batch", str(takes / "t1"), "-o", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(["batch", str(takes / "nope"), "-o", str(tmp_path / "o")]) == 2
    assert "nope: neither a scene folder nor a manifest" in capsys.readouterr().err


@pytest.fixture(scope="module")
def batch_run(takes, reference):
    """A manifest of two good takes (one with a seed override) and one with a truncated frame,
    run with two workers and --export csv."""
    bad = takes / "bad"
    if not bad.exists():
        shutil.copytree(takes / "t1", bad)
        frame = bad / "images" / "cam01" / "000002.jpg"
        frame.write_bytes(frame.read_bytes()[:300])
    m = write_manifest(takes / "manifest.toml",
                       '[[takes]]\nscene = "t1"\n[[takes]]\nname = "second"\nscene = "t2"\nseed = 7\n'
                       '[[takes]]\nscene = "bad"\n[takes.overrides]\ntracker = { particles = 20 }\n')
    out = takes / "out"
    argv = ["batch", str(m), "-o", str(out), "--workers", "2", "--particles", "20", "--export", "csv", "--no-progress"]
    rc = main(argv)
    return out, rc, argv


def test_batch_tracks_every_take_like_track(batch_run, reference):
    out, rc, _ = batch_run
    assert rc == 1  # one take failed
    assert (out / "t1" / "poses.jsonl").read_bytes() == reference[("t1", 0)]
    assert (out / "second" / "poses.jsonl").read_bytes() == reference[("t2", 7)]
    rows = summary(out)
    assert [rows[t]["state"] for t in ("t1", "second", "bad")] == ["done", "done", "failed"]
    assert rows["t1"]["frames"] == str(N_FRAMES) and float(rows["t1"]["fps"]) > 0
    assert float(rows["t1"]["mean_error_mm"]) > 0  # synth scenes carry a ground truth
    assert rows["bad"]["exit_code"] == "2" and "bad/images/cam01/000002.jpg" in rows["bad"]["message"]
    assert rows["bad"]["attempts"] == "1"  # bad input is never retried
    assert (out / "t1" / "csv" / "export.json").is_file() and (out / "t1" / "take.log").stat().st_size > 0
    md = (out / "summary.md").read_text()
    assert "| t1 | done |" in md and "| bad | failed | 2 |" in md


def test_rerun_skips_finished_takes(batch_run, reference):
    out, _, argv = batch_run
    before = (out / "t1" / "poses.jsonl").stat().st_mtime_ns
    assert main(argv) == 1
    rows = summary(out)
    assert rows["t1"]["state"] == "skipped" and rows["second"]["state"] == "skipped"
    assert rows["t1"]["message"] == "finished earlier"
    assert (out / "t1" / "poses.jsonl").stat().st_mtime_ns == before
    assert rows["bad"]["state"] == "failed" and rows["bad"]["attempts"] == "1"


def test_exit_1_is_retried_once(takes, tmp_path):
    """An output that cannot be written (poses.jsonl is a folder) fails with exit 1: retried
    once, then reported with both attempts."""
    out = tmp_path / "o"
    (out / "t1" / "poses.jsonl").mkdir(parents=True)
    assert main(["batch", str(takes / "t1"), "-o", str(out), *TRACK]) == 1
    row = summary(out)["t1"]
    assert row["state"] == "failed" and row["exit_code"] == "1" and row["attempts"] == "2"
    assert row["message"].startswith("retried after: ") and "poses.jsonl" in row["message"]


def _lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def test_worker_killed_mid_take_loses_nothing(numpy_take, tmp_path):
    """SIGKILL of the take's worker process after a few frames: the batch retries the take,
    which resumes from its checkpoint; poses.jsonl is byte-identical to an uninterrupted run."""
    from take_helpers import NUMPY_TAKE_ARGS, NUMPY_TAKE_FRAMES

    source, ref = numpy_take  # the 12-frame take and its uninterrupted run, shared with test_resume.py
    scene = tmp_path / "long"
    shutil.copytree(source, scene)
    n = NUMPY_TAKE_FRAMES
    args = list(NUMPY_TAKE_ARGS)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "stratapose", "batch", str(scene), "-o", str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    poses, pid_file = out / "long" / "poses.jsonl", out / "long" / "worker.pid"
    deadline = time.monotonic() + 120
    killed = False
    while time.monotonic() < deadline and proc.poll() is None:
        if _lines(poses) >= 3 and pid_file.exists():
            os.kill(int(pid_file.read_text()), signal.SIGKILL)
            killed = True
            break
        time.sleep(0.005)
    stdout, stderr = proc.communicate(timeout=300)
    assert killed, "the take finished before it could be killed"
    assert proc.returncode == 0, stderr.decode()
    assert poses.read_bytes() == (ref / "poses.jsonl").read_bytes()
    row = summary(out)["long"]
    assert row["state"] == "done" and row["attempts"] == "2" and row["resumed"] == "True"
    assert "worker lost (killed by signal 9)" in row["message"]
    runs = json.loads((out / "long" / "run.json").read_text())["runs"]
    assert len(runs) == 2 and sum(r["frames_tracked"] for r in runs) == n


@pytest.mark.slow
def test_local_cluster(takes, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    from stratapose.batch.driver import run_batch
    from stratapose.batch.manifest import read_takes

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        results = run_batch(read_takes([str(takes / "t1"), str(takes / "t2")]), tmp_path / "o",
                            scheduler=c.scheduler_address, particles=20, progress=False)
    assert [r["state"] for r in results] == ["done", "done"]
    assert (tmp_path / "o" / "t1" / "poses.jsonl").read_bytes() == reference[("t1", 0)]
    assert (tmp_path / "o" / "t2" / "poses.jsonl").read_bytes() == reference[("t2", 0)]
    assert summary(tmp_path / "o")["t2"]["state"] == "done"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_real_scheduler_and_worker_on_loopback(takes, reference, tmp_path):
    pytest.importorskip("distributed")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this python")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", ":0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        time.sleep(2)
        worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                   "--dashboard-address", ":0"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        out = tmp_path / "o"
        assert main(["batch", str(takes / "t1"), str(takes / "t2"), "-o", str(out), "--scheduler", address,
                     *TRACK]) == 0
        assert (out / "t1" / "poses.jsonl").read_bytes() == reference[("t1", 0)]
        assert (out / "t2" / "poses.jsonl").read_bytes() == reference[("t2", 0)]
        assert {r["state"] for r in summary(out).values()} == {"done"}
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                p.wait(timeout=30)
