"""The OpenCL cue example of docs/plugins.md, extracted from the page and run.

The page marks each file of the example with ``<!-- file: PATH -->`` before its code block;
the files are written to a temporary package folder, found through a dist-info entry point,
evaluated on the OpenCL and the NumPy path (identical sums and counts) and used by
``stratapose track`` on both backends.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from stratapose.cli import main
from stratapose.errors import NoDeviceError
from stratapose.plugin.context import CueContext, FrameData, ParticleBatch, check_cue_output

DOC = Path(__file__).resolve().parents[1] / "docs" / "plugins.md"
FILE = re.compile(r"<!-- file: (\S+) -->\n```[a-z]*\n(.*?)\n```", re.S)


def doc_files() -> dict[str, str]:
    """``{path: text}`` of the files the page marks."""
    return {path: text + "\n" for path, text in FILE.findall(DOC.read_text())}


@pytest.fixture
def example(tmp_path, monkeypatch, dist_info):
    files = doc_files()
    assert set(files) == {"stratapose_joints/origins_outside.cl", "stratapose_joints/__init__.py"}
    for path, text in files.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    dist_info(tmp_path, "stratapose-joints", "0.1", {"stratapose-joints": "stratapose_joints"})
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("stratapose_joints", None)
    import stratapose_joints

    yield stratapose_joints
    sys.modules.pop("stratapose_joints", None)


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("joints") / "s"
    assert main(["synth", str(folder), "--num-frames", "3", "--cameras", "3", "--size", "160x120",
                 "--no-progress"]) == 0
    return folder


def _opencl():
    from stratapose.backends.opencl import OpenCLBackend

    try:
        return OpenCLBackend()
    except NoDeviceError as exc:  # pragma: no cover - machines without OpenCL; a build failure raises
        pytest.skip(f"no OpenCL device: {exc}")


def test_the_documented_kernel_and_numpy_paths_agree(example, scene):
    from stratapose.backends.compute import Compute
    from stratapose.plugins.body_models import Paper22
    from stratapose.scene.load import load_scene
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.settings import SegmentationSettings
    from stratapose.scene.segmentation.silhouettes import segment

    backend = _opencl()
    sc = load_scene(scene)
    bodies = tuple(Paper22(p.person) for p in sc.people)
    images = FrameReader(sc).read(sc.init_frame)
    sils = segment(images, sc.rig, SegmentationSettings(method="chroma"))
    data = FrameData(sc.init_frame, list(images), list(sils))
    rng = np.random.default_rng(3)
    params = np.stack([b.inverse(j)[None] + rng.normal(0, 0.05, (57, 22)) for b, j in zip(bodies, sc.init_joints())])
    params[..., 0:3] += rng.normal(0, 0.2, params[..., 0:3].shape)
    transforms = np.ascontiguousarray(np.stack([b.transforms(p) for b, p in zip(bodies, params)]), np.float32)
    out = {}
    for name, compute in (("opencl", backend.compute), ("numpy", Compute("numpy", "cpu (numpy)"))):
        context = CueContext(rig=sc.rig, bodies=bodies, person_ids=tuple(p.id for p in sc.people), fps=sc.fps,
                             cue_names=("joints-in-silhouette",), compute=compute)
        cue = example.JointsInSilhouette(context, {})
        cue.prepare_frame(data)
        out[name] = []
        for layer, parts in enumerate(bodies[0].layout.layers):
            batch = ParticleBatch(layer, parts, params, transforms, layout=bodies[0].layout)
            res = cue.evaluate(batch)
            check_cue_output("joints-in-silhouette", res, batch, True, len(sc.rig))
            out[name].append(res)
    for (s1, c1), (s2, c2) in zip(out["opencl"], out["numpy"]):
        np.testing.assert_array_equal(s1, s2)
        np.testing.assert_array_equal(c1, c2)
        assert c1.sum() > 0 and 0 < s1.sum() < c1.sum()


def test_track_with_the_documented_cue(example, scene, tmp_path):
    _opencl()
    cfg = tmp_path / "tracker.toml"
    cfg.write_text('[tracker]\ncues = ["overlap", "joints-in-silhouette"]\n[weights]\njoints-in-silhouette = 0.5\n')
    runs = {}
    for backend in ("opencl", "numpy"):
        out = tmp_path / backend
        assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--particles", "30",
                     "--no-progress", "--backend", backend]) == 0
        runs[backend] = (out / "poses.jsonl").read_text()
    assert [json.loads(line)["frame"] for line in runs["numpy"].splitlines()] == [0, 1, 2]
    assert runs["opencl"] == runs["numpy"]  # the engine's backends and the cue's two paths agree bit for bit
