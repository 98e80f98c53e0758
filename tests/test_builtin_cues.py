from __future__ import annotations

from stratapose.cli import main
from stratapose.tracking.config import load_config
from stratapose.scene.load import load_scene
from stratapose.tracking.tracker import Tracker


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


def test_colour_model_file_is_saved_and_then_used(tmp_path):
    import numpy as np

    from stratapose.backends.colour_model import ColourModel

    scene = tmp_path / "s"
    assert main(["synth", str(scene), "--num-frames", "3", "--cameras", "2", "--size", "160x120",
                 "--no-progress"]) == 0
    assert main(["track", str(scene), "-o", str(tmp_path / "a"), "--particles", "8", "--backend", "numpy",
                 "--no-progress", "--save-colour"]) == 0
    path = scene / "people" / "alice.colour.npz"
    model = ColourModel.load(path)
    # tamper with the saved model: the tracker must use the file, not rebuild it
    hsv = [np.where(np.isfinite(h), np.float32(0.0), h).astype(np.float32) for h in model.hsv]
    ColourModel(model.segment, model.points, tuple(hsv)).save(path)
    assert main(["track", str(scene), "-o", str(tmp_path / "b"), "--particles", "8", "--backend", "numpy",
                 "--no-progress"]) == 0
    a = (tmp_path / "a" / "poses.jsonl").read_bytes()
    b = (tmp_path / "b" / "poses.jsonl").read_bytes()
    assert a != b
