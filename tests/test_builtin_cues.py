from __future__ import annotations

from stratapose.cli import main
from stratapose.config import load_config
from stratapose.scene import load_scene
from stratapose.tracker import Tracker


def test_builtin_cues_share_one_backend_call_per_layer(tmp_path):
    scene = tmp_path / "s"
    assert main(["synth", str(scene), "--num-frames", "3", "--cameras", "2", "--size", "160x120",
                 "--no-progress"]) == 0
    cfg = load_config()
    cfg["tracker"]["particles"] = 8
    tr = Tracker(load_scene(scene), cfg, backend="numpy")
    tr.setup()
    calls = []
    real = tr.backend.evaluate

    def counting(cues, transforms, parts, settings=None):
        calls.append((tuple(cues), tuple(parts)))
        return real(cues, transforms, parts, settings)

    tr.backend.evaluate = counting
    tr.run([0, 1, 2], lambda f, e: None)
    assert calls == [(("overlap", "edge-dt", "colour"), (0,)), (("overlap", "edge-dt", "colour"), (1, 2, 3, 4))] * 3
