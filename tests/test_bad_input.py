"""The bad-input corpus (issue 12): each case makes a small broken scene, config or flag from
one synth scene and states the exit code and the message `stratapose track` (or `validate`)
must give; never a traceback. Warnings for what is accepted but probably not meant.

The judge of every message is the case's own statement of the file and key it must name.
"""

from __future__ import annotations

import errno
import json
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from stratapose.cli import main

N_FRAMES = 4
ARGS = ["--particles", "20", "--no-progress"]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    s = tmp_path_factory.mktemp("bad") / "s"
    assert main(["synth", str(s), "--num-frames", str(N_FRAMES), "--cameras", "2", "--size", "160x120",
                 "--no-progress"]) == 0
    return s


@pytest.fixture
def scene(base, tmp_path) -> Path:
    s = tmp_path / "s"
    shutil.copytree(base, s)
    return s


def truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


# ------------------------------------------------------------------- the corpus: (make, argv, code, message)
def _config(text: str):
    def make(s: Path) -> list[str]:
        (s.parent / "t.toml").write_text(text)
        return ["--config", str(s.parent / "t.toml")]
    return make


def _frame(cam: str, f: int, how: str):
    def make(s: Path) -> list[str]:
        p = s / "images" / cam / f"{f:06d}.jpg"
        if how == "truncate":
            truncate(p)
        elif how == "empty":
            p.write_bytes(b"")
        elif how == "garbage":
            p.write_bytes(np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8).tobytes())
        return []
    return make


def _colour_npz(s: Path) -> list[str]:
    (s / "people" / "alice.colour.npz").write_bytes(b"PK\x03\x04 not really a zip")
    return []


CASES = {
    "seed-negative": (lambda s: ["--seed", "-1"], 2, ["--seed must be an integer >= 0, got -1"]),
    "threads-0": (lambda s: ["--threads", "0"], 2, ["--threads"]),
    "particles-huge": (lambda s: ["--particles", "10000000"], 2,
                       ["tracker.particles = 10000000", "GB of memory", "--particles"]),
    "noise-inf": (_config("[dynamics.paper]\ntorso_translation_sd = inf\n"), 2,
                  ["[dynamics.paper] torso_translation_sd", "inf"]),
    "noise-nan": (_config("[dynamics.paper]\ntorso_translation_sd = nan\n"), 2,
                  ["[dynamics.paper] torso_translation_sd", "nan"]),
    "adaptive-noise-negative": (_config("[dynamics.paper]\nadaptive_noise = { l_leg = -1.0 }\n"), 2,
                                ["[dynamics.paper] adaptive_noise.l_leg", "-1.0"]),
    "still-fraction-over-1": (_config("[dynamics.paper]\nstill_fraction = 2\n"), 2,
                              ["[dynamics.paper] still_fraction", "[0, 1]", "2"]),
    "k-hue-word": (_config('[cue.colour]\nk_hue = "wide"\n'), 2, ["t.toml", "[cue.colour] k_hue", "'wide'"]),
    "unknown-cue": (_config('[tracker]\ncues = ["overlap", "nosuch"]\n'), 2,
                    ["t.toml", "tracker.cues", "'nosuch'"]),
    "weights-misspelt": (_config("[weights]\nedeg = 1.0\n"), 2, ["t.toml", "[weights] edeg"]),
    "weights-edge-dt": (_config('[weights]\n"edge-dt" = 1.0\n'), 2, ["t.toml", "[weights] edge-dt", 'key "edge"']),
    "frame-truncated": (_frame("cam00", 2, "truncate"), 2, ["images/cam00/000002.jpg", "truncated"]),
    "frame-empty": (_frame("cam01", 1, "empty"), 2, ["images/cam01/000001.jpg"]),
    "frame-garbage": (_frame("cam01", 3, "garbage"), 2, ["images/cam01/000003.jpg"]),
    "colour-npz-corrupt": (_colour_npz, 2, ["people/alice.colour.npz", "cannot read a colour model"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_its_message(scene, tmp_path, capsys, case):
    make, code, wanted = CASES[case]
    extra = make(scene)
    rc = main(["track", str(scene), "-o", str(tmp_path / "o"), *ARGS, *extra])
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err
    line = [ln for ln in err.splitlines() if ln.startswith("stratapose track: error: ")]
    assert line, err
    for w in wanted:
        assert w in err, (w, err)


def test_validate_all_frames_decodes_every_frame(scene, capsys):
    truncate(scene / "images" / "cam00" / "000002.jpg")
    (scene / "images" / "cam01" / "000003.jpg").write_bytes(b"")
    assert main(["validate", str(scene)]) == 0  # headers and first frames only
    capsys.readouterr()
    assert main(["validate", str(scene), "--all-frames"]) == 2
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and "images/cam00/000002.jpg" in out[0] and "images/cam01/000003.jpg" in out[1], out


def test_a_truncated_frame_stops_the_run_resumably(scene, tmp_path, capsys):
    """The frames before the bad one are kept; once the file is repaired --resume finishes
    the run byte-identical to a run on the intact scene."""
    ref = tmp_path / "ref"
    assert main(["track", str(scene), "-o", str(ref), *ARGS]) == 0
    frame = scene / "images" / "cam00" / "000002.jpg"
    good = frame.read_bytes()
    truncate(frame)
    out = tmp_path / "o"
    assert main(["track", str(scene), "-o", str(out), *ARGS]) == 2
    assert "000002.jpg" in capsys.readouterr().err
    assert (out / "poses.jsonl").read_bytes() == b"".join((ref / "poses.jsonl").read_bytes().splitlines(True)[:2])
    frame.write_bytes(good)
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 0
    assert (out / "poses.jsonl").read_bytes() == (ref / "poses.jsonl").read_bytes()


def test_full_disk_exits_1_and_stays_resumable(scene, tmp_path, capsys, monkeypatch):
    from stratapose.tracking import output

    ref = tmp_path / "ref"
    assert main(["track", str(scene), "-o", str(ref), *ARGS]) == 0
    real = output.PosesWriter.write
    calls = {"n": 0}

    def write(self, line):
        calls["n"] += 1
        if calls["n"] == 3:
            self.fh.write(line.encode()[:10])  # half a line, as a full disk leaves it
            self.fh.flush()
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        real(self, line)

    monkeypatch.setattr(output.PosesWriter, "write", write)
    out = tmp_path / "o"
    assert main(["track", str(scene), "-o", str(out), *ARGS]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "poses.jsonl" in err and "--resume" in err, err
    monkeypatch.setattr(output.PosesWriter, "write", real)
    assert main(["track", str(scene), "-o", str(out), *ARGS, "--resume"]) == 0
    assert (out / "poses.jsonl").read_bytes() == (ref / "poses.jsonl").read_bytes()


def test_unwritable_output_folder_exits_1(scene, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["track", str(scene), "-o", str(blocker / "o"), *ARGS]) == 1
    err = capsys.readouterr().err
    assert "cannot write the output" in err and str(blocker) in err, err


# ------------------------------------------------------------------- warnings (accepted, named)
def _warned(caplog, scene, tmp_path, *extra, frames="0:1") -> str:
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="stratapose"):
        assert main(["track", str(scene), "-o", str(tmp_path / "w"), *ARGS, "--frames", frames, "--force",
                     *extra]) == 0
    return "\n".join(r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING)


def test_extra_camera_folder_warns(scene, tmp_path, caplog):
    shutil.copytree(scene / "images" / "cam01", scene / "images" / "cam07")
    msg = _warned(caplog, scene, tmp_path)
    assert "'cam07' is not in the calibration" in msg, msg


def test_unequal_frame_counts_warn(scene, tmp_path, caplog):
    (scene / "images" / "cam01" / f"{N_FRAMES - 1:06d}.jpg").unlink()
    msg = _warned(caplog, scene, tmp_path)
    assert "different frame counts" in msg and f"cam00: {N_FRAMES}" in msg and f"cam01: {N_FRAMES - 1}" in msg, msg


def test_init_outside_every_view_and_cameras_seeing_nothing_warn(scene, tmp_path, caplog):
    init = json.loads((scene / "init.json").read_text())
    for joints in (p["joints"] for p in init["people"].values()):
        for name in joints:
            joints[name] = [joints[name][0], joints[name][1], joints[name][2] + 50.0]  # 50 m up
    (scene / "init.json").write_text(json.dumps(init))
    msg = _warned(caplog, scene, tmp_path)
    assert "person alice: every init.json joint is outside every camera's view" in msg, msg
    assert "camera cam00 sees no joint" in msg and "camera cam01 sees no joint" in msg, msg


def test_long_shin_and_zero_weights_warn(scene, tmp_path, caplog):
    person = scene / "people" / "alice.toml"
    person.write_text(person.read_text().replace("\nshin = ", "\nshin = 42.0\n#", 1))
    (tmp_path / "z.toml").write_text("[weights]\noverlap = 0.0\nedge = 0.0\ncolour = 0.0\n")
    msg = _warned(caplog, scene, tmp_path, "--config", str(tmp_path / "z.toml"))
    assert "lengths.shin = 42 m is longer than the person's height" in msg and "alice.toml" in msg, msg
    assert "every cue weight of the run is 0" in msg, msg


# ------------------------------------------------------------------- long run (slow)
@pytest.mark.slow
def test_long_run_memory_is_flat():
    """2 000 frames replaying a 100-frame take through MemorySource: RSS flat within 5 % after
    the warm-up (the full 10 000-frame figure: `stratapose bench longrun`)."""
    from stratapose.bench.longrun import run_longrun

    r = run_longrun(frames=2000, take_frames=100, every=100, warmup=300, particles=100, log=lambda m: None)
    assert r["frames"] == 2000 and len(r["samples"]) == 17
    assert r["rss_flat"], r
