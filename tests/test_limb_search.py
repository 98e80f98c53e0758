"""Limb re-search (stratapose.tracking.limb_search): a raised arm started hanging is found
again within a few frames, judged against the synthetic truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stratapose.errors import InputError
from stratapose.tracking.config import load_config, validate

from take_helpers import wave_with_hanging_arm


@pytest.fixture(scope="module")
def wave_wrong_arm(tmp_path_factory):
    """A synth wave (the left arm raised) whose init.json has the left arm hanging."""
    return wave_with_hanging_arm(tmp_path_factory.mktemp("limb") / "scene", num_frames=9, cameras=4, size=(320, 240))


def _wrist_errors(folder, patience, seed=0):
    from stratapose.scene.load import load_scene
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(folder, truth=False)
    truth = {o["frame"]: o for o in map(json.loads, (folder / "groundtruth.jsonl").read_text().splitlines())}
    cfg = load_config()
    cfg["tracker"]["particles"] = 150
    cfg["tracker"]["limb_search_patience"] = patience
    errors, searches = [], 0
    with Tracker(scene, cfg, seed=seed, backend="auto") as t:
        t.setup()
        for f, est in t.frames(list(scene.frames)[1:]):
            wrist = est["alice"]["joints"][5]  # l_wrist
            errors.append(float(np.linalg.norm(wrist - np.asarray(truth[f]["people"]["alice"]["joints"]["l_wrist"]))))
        if t.limb_search is not None:
            searches = t.limb_search.stats["searches"]
    return np.array(errors), searches


def test_a_lost_arm_is_found_again_by_the_search(wave_wrong_arm, monkeypatch):
    from stratapose.tracking import limb_search

    monkeypatch.setattr(limb_search, "DEFAULT_SETTINGS", limb_search.LimbSearchSettings(restarts=1, steps=8))
    on, searches = _wrist_errors(wave_wrong_arm, patience=2)
    off, none = _wrist_errors(wave_wrong_arm, patience=0)
    assert searches >= 1 and none == 0
    assert off[0] > 0.5 and on[0] > 0.5  # both start with the arm about a metre off
    # the search (at the second tracked frame) finds it: from the third frame on the wrist is
    # typically within 8 cm of the truth and never 20 cm off (a fast wave at 150 particles) ...
    assert np.median(on[2:]) < 0.08 and np.all(on[2:] < 0.20), np.round(on, 3)
    # ... while the dynamics alone still have it 40 cm or more off at the last frame
    assert np.all(off > 0.4), np.round(off, 3)


def test_limb_search_patience_is_checked():
    with pytest.raises(InputError, match="tracker.limb_search_patience"):
        validate({"tracker": {"limb_search_patience": -1}}, "t.toml")
    assert load_config()["tracker"]["limb_search_patience"] == 0
