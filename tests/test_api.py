"""The library API: the documented script runs as written, frame sources, config overrides,
bad arguments, and the refusal to track in a child forked after OpenCL was initialised."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import stratapose
from stratapose.cli import main
from stratapose.errors import InputError, NoDeviceError, StrataposeError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "api.md"


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("api") / "s"
    assert main(["synth", str(folder), "--num-frames", "4", "--cameras", "3", "--size", "200x150",
                 "--no-progress"]) == 0
    return folder


def test_the_documented_script_runs(tmp_path, monkeypatch):
    code = re.findall(r"```python\n(.*?)```", DOCS.read_text(), re.S)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(DOCS), "exec"), {})


def test_track_equals_the_command_line(scene, tmp_path):
    assert main(["track", str(scene), "-o", str(tmp_path / "o"), "--particles", "40", "--backend", "numpy",
                 "--seed", "2", "--no-progress"]) == 0
    import json

    lines = [json.loads(x) for x in (tmp_path / "o" / "poses.jsonl").read_text().splitlines()]
    cfg = stratapose.load_config(overrides={"tracker": {"particles": 40}})
    results = list(stratapose.track(str(scene), cfg, seed=2, backend="numpy"))
    assert [r.frame for r in results] == [ln["frame"] for ln in lines]
    for r, ln in zip(results, lines):
        p = r.people["alice"]
        assert p.params.tolist() == ln["people"]["alice"]["params"]
        assert p.joints.tolist() == list(ln["people"]["alice"]["joints"].values())
        assert list(p.confidence) == list(ln["people"]["alice"]["confidence"])
        assert list(p.lost) == ln["people"]["alice"]["lost"]


def test_a_memory_source_with_masks_tracks_like_the_folder(scene):
    from stratapose.scene.reader import FrameReader

    sc = stratapose.load_scene(scene)
    with FrameReader(sc) as reader:
        images = {f: reader.read(f) for f in sc.frames}
        masks = {f: reader.read_masks(f) for f in sc.frames}
    cfg = stratapose.load_config(overrides={"tracker": {"particles": 30}})
    source = stratapose.MemorySource(sc.rig, [(p.id, p.person) for p in sc.people], sc.init, images, masks=masks,
                                     fps=sc.fps, frames=sc.frames)
    from_memory = list(stratapose.track(source, cfg, backend="numpy"))
    import dataclasses

    from stratapose.scene.segmentation.settings import SegmentationSettings

    with_masks = dataclasses.replace(sc, segmentation=SegmentationSettings(method="masks"))
    from_folder = list(stratapose.track(with_masks, cfg, backend="numpy"))
    for a, b in zip(from_memory, from_folder):
        np.testing.assert_array_equal(a.people["alice"].params, b.people["alice"].params)
    # a wrong image is refused, naming the frame and the camera
    bad = dict(images)
    bad[1] = [img[:-1] for img in images[1]]
    source = stratapose.MemorySource(sc.rig, [(p.id, p.person) for p in sc.people], sc.init, bad, masks=masks,
                                     fps=sc.fps, frames=sc.frames)
    with pytest.raises(InputError, match=r"frame 1, camera cam00: images must be uint8"):
        list(stratapose.track(source, cfg, backend="numpy"))


def test_overrides_and_arguments_are_checked(scene):
    with pytest.raises(InputError, match=r"overrides: unknown key tracker.particle "):
        stratapose.load_config(overrides={"tracker": {"particle": 3}})
    with pytest.raises(InputError, match=r"seed must be an integer >= 0, got -1"):
        stratapose.Tracker(scene, seed=-1)
    with pytest.raises(InputError, match=r"threads must be an integer >= 1, got 0"):
        stratapose.Tracker(scene, threads=0)
    with pytest.raises(InputError, match=r"config must be None, a path or a dict"):
        stratapose.Tracker(scene, config=3)


def test_the_tracker_refuses_to_run_in_a_child_forked_after_opencl(scene):
    from stratapose.backends.compute import make_compute

    try:
        make_compute("opencl")
    except NoDeviceError as exc:
        pytest.skip(f"no OpenCL device: {exc}")
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 3
        try:
            stratapose.Tracker(scene, backend="auto")
        except StrataposeError as exc:
            os.write(write, str(exc).encode())
            code = 0
        except BaseException as exc:  # pragma: no cover - reported through the pipe
            os.write(write, f"unexpected {type(exc).__name__}: {exc}".encode())
        finally:
            os._exit(code)
    os.close(write)
    _, status = os.waitpid(pid, 0)
    message = os.read(read, 4096).decode()
    os.close(read)
    assert os.waitstatus_to_exitcode(status) == 0, message
    assert "forked after OpenCL was initialised" in message and "spawn" in message
