"""``stratapose init`` and ``stratapose model`` on the real recordings (slow; the data set's
folder must be present): in every view, the fitted model's silhouette IoU with the masks is
at least the visual hull's IoU there minus 0.1 (the hull is about the best any body model can
reach; the figures come from the model command's own printout, whose hull reference is
tested in tests/test_init_search.py)."""

from __future__ import annotations

import re

import pytest

from stratapose.cli import main
from test_segmentation_methods_real import surrey_scene

pytestmark = [pytest.mark.realdata, pytest.mark.slow]


def _per_view(text: str) -> dict[str, tuple[float, float, float]]:
    rows = re.findall(r"^  (\w+): ([0-9.]+) -> ([0-9.]+) \(hull ([0-9.]+)\)$", text, re.M)
    return {cam: (float(a), float(b), float(h)) for cam, a, b, h in rows if cam != "mean"}


def test_surrey_init_and_model_reach_the_hull(tmp_path, shared, capsys):
    root = surrey_scene(tmp_path / "surrey", shared)
    assert main(["init", str(root)]) == 0
    out = capsys.readouterr().out
    assert "hull 1.5" in out or "hull 1.4" in out or "hull 1.6" in out, out  # the dancer stands whole
    assert main(["model", str(root), "--force"]) == 0
    views = _per_view(capsys.readouterr().out)
    assert len(views) == 8
    print("Surrey IoU per view (before, after, hull):", views)
    short = {cam: round(h - 0.1 - b, 3) for cam, (a, b, h) in views.items() if b < h - 0.1}
    assert not short, f"views short of the hull's IoU - 0.1 by: {short}"


def test_parsec_init_and_a_single_frame_fit_on_its_own_masks(tmp_path, shared, capsys):
    """The PARSEC frame read as it is (BMP names, Bouguet calibration, its foreground maps as
    [masks]); init and a one-round fit of the single frame with the silhouette cues only (grey
    images: no colour cue)."""
    rec = shared("real", "parsec-bodytrack-frame")
    for i in range(1, 5):
        shared("real", "parsec-bodytrack-frame", "CALIB", f"Camera{i}.cal")
        shared("real", "parsec-bodytrack-frame", f"CAM{i}", "image0000.bmp")
        shared("real", "parsec-bodytrack-frame", f"FG{i}", "image0000.bmp")
    root = tmp_path / "parsec"
    assert main(["scene", "new", str(root), "--calibration", *[str(rec / "CALIB" / f"Camera{i}.cal") for i in range(1, 5)],
                 "--frames", f"{rec}/CAM{{index1}}/image{{frame:04d}}.bmp",
                 "--masks", f"{rec}/FG{{index1}}/image{{frame:04d}}.bmp", "--up", "+z"]) == 0
    cfg = tmp_path / "tracker.toml"
    cfg.write_text('[tracker]\ncues = ["overlap", "edge-dt"]\n')
    assert main(["init", str(root), "--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "found 1 people" in out, out
    assert main(["model", str(root), "--config", str(cfg), "--rounds", "1", "--force"]) == 0
    views = _per_view(capsys.readouterr().out)
    print("PARSEC IoU per view (before, after, hull):", views)
    assert len(views) == 4
    before = sum(a for a, _, _ in views.values()) / 4
    after = sum(b for _, b, _ in views.values()) / 4
    assert after > before + 0.05 and all(b > a - 0.01 for a, b, _ in views.values()), views
