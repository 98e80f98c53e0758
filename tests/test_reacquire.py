"""Re-acquisition (tracking/reacquire.py): a person lost in the frame is searched for in the
visual hull, reported absent while no blob is left for them and brought back when one is;
sampling a subset of the people (tracking/subset.py); partial blob matching; the absent
rule's in-view guard.

The tracking tests use a two-person walk (16 frames, 3 cameras, 160x120, 40 particles)
whose images of frames 7-10 are painted over with the backdrop colour where the people are
(the keyer then sees no one: they are gone from the volume and come back at frame 11; the
trigger counts from frame 6, after the lost flag's warm-up); the truth still has them, so
"where they are" is judged from it. The search is made shorter for these tests
(``reacquire.DEFAULT_SETTINGS``). The slow tests track ``synth --motion exit`` takes.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from stratapose.errors import InputError
from stratapose.tracking.config import DEFAULTS
from stratapose.tracking.hull import Blob
from stratapose.tracking.init_search import match_blobs
from stratapose.tracking.particles import ParticleSet
from stratapose.tracking.resampling import get_resampler
from stratapose.tracking.sampling import LayerFitness, sample_frame
from stratapose.tracking.subset import sample_subset

BLANK = range(7, 11)  # frames in which nobody is seen
PATIENCE = 2
SHORT = dict(iterations=10, refine=4, limb_restarts=1, restart=6)


def _blob(height: float, x: float = 0.0) -> Blob:
    return Blob(np.array([x, 0.0, 0.0]), np.array([x, 0.0]), float(height), 0.1)


# --------------------------------------------------------------------------------------------
# partial matching of blobs to people
# --------------------------------------------------------------------------------------------
def _brute_force(heights, blob_heights, colour, tolerance):
    """Every assignment person -> blob or None (distinct blobs, within tolerance): the most
    people matched, then the least summed |height difference| + colour distance."""
    best, best_key = {}, None
    for choice in itertools.product([None, *range(len(blob_heights))], repeat=len(heights)):
        used = [j for j in choice if j is not None]
        if len(used) != len(set(used)):
            continue
        if any(j is not None and abs(blob_heights[j] - h) > tolerance for h, j in zip(heights, choice)):
            continue
        cost = sum(abs(blob_heights[j] - h) + (colour[i, j] if colour is not None else 0.0)
                   for i, (h, j) in enumerate(zip(heights, choice)) if j is not None)
        key = (-len(used), cost)
        if best_key is None or key < best_key:
            best, best_key = {i: j for i, j in enumerate(choice) if j is not None}, key
    return best


def test_partial_matching_matches_the_most_people_then_the_least_cost():
    rng = np.random.default_rng(0)
    for _ in range(300):
        n_people, n_blobs = rng.integers(0, 5), rng.integers(0, 5)
        heights = rng.uniform(1.4, 1.9, n_people)
        blob_heights = rng.uniform(1.2, 1.9, n_blobs)
        colour = rng.uniform(0, 0.5, (n_people, n_blobs)) if rng.random() < 0.5 and n_blobs else None
        found = [_blob(h, x=float(k)) for k, h in enumerate(blob_heights)]
        people = [(f"p{i}", float(h)) for i, h in enumerate(heights)]
        got = match_blobs(people, found, colour, partial=True, tolerance=0.2)
        want = _brute_force(heights, blob_heights, colour, 0.2)
        index = {id(b): k for k, b in enumerate(found)}
        assert {pid: index[id(b)] for pid, b in got.items()} == {f"p{i}": j for i, j in want.items()}


def test_partial_matching_leaves_a_person_without_a_blob_instead_of_failing():
    found = [_blob(1.60)]
    assert match_blobs([("a", 1.72), ("b", 1.62)], found, partial=True, tolerance=0.3) == {"b": found[0]}
    assert match_blobs([("a", 1.72)], [_blob(1.20)], partial=True, tolerance=0.3) == {}
    with pytest.raises(InputError, match="found 1 people"):  # init still needs everyone
        match_blobs([("a", 1.72), ("b", 1.62)], found)


# --------------------------------------------------------------------------------------------
# sampling a subset of the people
# --------------------------------------------------------------------------------------------
LAYERS = [[0], [1, 2]]
PART_PARAMS = [[0, 1], [2], [3]]
TARGET = np.array([[0.5, -0.2, 0.3, 0.1], [2.0, 2.0, 2.0, 2.0], [-0.4, 0.6, -0.1, 0.2]])
NOISE = np.array([0.3, 0.2, 0.1])  # per person: the proposal's spread depends on who it moves


class _Proposal:
    def __init__(self, who=None) -> None:
        self.who = who  # driver index -> person (None: the same)

    def propagate(self, person, layer, params, state, rng, scale):
        p = person if self.who is None else self.who[person]
        cols = [c for part in LAYERS[layer] for c in PART_PARAMS[part]]
        out = params.copy()
        out[:, cols] += rng.normal(0.0, NOISE[p], (params.shape[0], len(cols))) * scale.mean(axis=1, keepdims=True)
        return out, {}


def _fitness(params_list, layer, people):
    out = np.zeros((len(people), len(LAYERS[layer]), params_list[0].shape[0]))
    for q, (p, x) in enumerate(zip(people, params_list)):
        for k, part in enumerate(LAYERS[layer]):
            cols = PART_PARAMS[part]
            out[q, k] = -np.square(x[:, cols] - TARGET[p, cols]).sum(axis=1)
    return out


def test_sample_subset_samples_the_chosen_people_as_the_driver_does_them_alone():
    rng = np.random.default_rng(4)
    n = 32
    sets = [ParticleSet(rng.normal(size=(n, 4)), np.ones((n, 3))) for _ in range(3)]
    held = [rng.normal(size=4) for _ in range(3)]
    seen = []

    def evaluate_all(params_list, layer):
        assert len(params_list) == 3
        seen.append(params_list[1].copy())
        return LayerFitness(_fitness(params_list, layer, [0, 1, 2]))

    resampler = get_resampler("systematic")

    def sample(s, evaluate, proposal, scales):
        return sample_frame(s, evaluate, proposal, LAYERS, PART_PARAMS, resampler, np.random.default_rng(9),
                            scales=scales)

    scales = [np.full((n, 3), 1.5), np.full((n, 3), 7.0), np.full((n, 3), 0.5)]
    got = sample_subset(sample, sets, evaluate_all, _Proposal(), [0, 2], held, scales)
    # the reference: the driver given people 0 and 2 alone, with their own fitness and noise
    ref = sample_frame([sets[0], sets[2]], lambda xs, layer: _fitness(xs, layer, [0, 2]), _Proposal([0, 2]),
                       LAYERS, PART_PARAMS, resampler, np.random.default_rng(9), scales=[scales[0], scales[2]])
    for p, r in ((0, 0), (2, 1)):
        np.testing.assert_array_equal(got.sets[p].params, ref.sets[r].params)
        np.testing.assert_array_equal(got.sets[p].fitness, ref.sets[r].fitness)
        np.testing.assert_array_equal(got.confidence[p], ref.confidence[r])
    assert got.sets[1] is sets[1]  # not sampled: the same set
    assert np.all(got.confidence[1] == 0.0)
    assert seen and all(np.array_equal(x, np.repeat(held[1][None], n, axis=0)) for x in seen)
    none = sample_subset(sample, sets, evaluate_all, _Proposal(), [], held, scales)
    assert all(a is b for a, b in zip(none.sets, sets)) and np.all(none.confidence == 0.0)


# --------------------------------------------------------------------------------------------
# config
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [-1, 2.5, True, "3"])
def test_reacquire_patience_is_validated(value):
    from stratapose.tracking.config import validate

    with pytest.raises(InputError, match="tracker.reacquire_patience"):
        validate({"tracker": {"reacquire_patience": value}}, "t.toml")
    assert validate({"tracker": {"reacquire_patience": 0}})["tracker"]["reacquire_patience"] == 0


# --------------------------------------------------------------------------------------------
# tracking: gone in frames 6-9, back at 10
# --------------------------------------------------------------------------------------------
def _paint_out(scene: Path, frames) -> None:
    """Paint the people of ``frames`` over with the median backdrop colour in every image."""
    for cam in sorted((scene / "masks").iterdir()):
        for f in frames:
            mask = cv2.imread(str(cam / f"{f:06d}.png"), cv2.IMREAD_UNCHANGED)
            path = scene / "images" / cam.name / f"{f:06d}.jpg"
            image = cv2.imread(str(path))
            body = cv2.dilate((mask > 0).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
            image[body] = np.median(image[~body], axis=0).astype(np.uint8)
            cv2.imwrite(str(path), image)


@pytest.fixture(scope="module")
def short_search():
    from stratapose.tracking import reacquire

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reacquire, "DEFAULT_SETTINGS", reacquire.ReacquireSettings(**SHORT))
        yield


@pytest.fixture(scope="module")
def gone(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reacquire")
    scene = folder / "scene"
    assert main(["synth", str(scene), "--people", "2", "--num-frames", "16", "--cameras", "3", "--size", "160x120",
                 "--no-progress"]) == 0
    _paint_out(scene, BLANK)
    config = folder / "tracker.toml"
    config.write_text(f"[tracker]\nparticles = 40\nreacquire_patience = {PATIENCE}\n")
    return scene, config


@pytest.fixture(scope="module")
def tracked(gone, short_search, tmp_path_factory):
    """``stratapose track`` of the scene (seed 3): the output folder."""
    scene, config = gone
    out = tmp_path_factory.mktemp("tracked") / "out"
    assert main(["track", str(scene), "-o", str(out), "--config", str(config), "--seed", "3", "--no-progress"]) == 0
    return out


def _lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "poses.jsonl").read_text().splitlines()]


def _truth(scene: Path) -> dict[int, dict]:
    return {obj["frame"]: obj for obj in map(json.loads, (scene / "groundtruth.jsonl").read_text().splitlines())}


def test_people_gone_from_the_frame_are_absent_and_found_again_with_their_identity(gone, tracked, capsys):
    scene, _ = gone
    out = tracked
    lines = _lines(out)
    truth = _truth(scene)
    for pid, other in (("alice", "bob"), ("bob", "alice")):
        absent = [obj["frame"] for obj in lines if obj["people"][pid] == {"absent": True}]
        assert absent, f"{pid} never reported absent"
        assert absent == list(range(absent[0], absent[-1] + 1)), "one absent span"
        # lost for PATIENCE frames once the images are empty, then absent while they stay empty
        assert BLANK[0] <= absent[0] <= BLANK[0] + PATIENCE
        assert BLANK[-1] <= absent[-1] <= BLANK[-1] + 2  # looked for every 2nd frame
        back = absent[-1] + 1
        for obj in lines:
            if obj["frame"] not in absent:
                assert set(obj["people"][pid]) == {"joints", "params", "confidence", "lost"}
        pelvis = np.array(lines[back]["people"][pid]["joints"]["pelvis"])
        assert np.linalg.norm(pelvis - truth[back]["people"][pid]["joints"]["pelvis"]) < 0.15
        assert np.linalg.norm(pelvis - truth[back]["people"][other]["joints"]["pelvis"]) > 0.5  # not swapped
    run = json.loads((out / "run.json").read_text())
    assert run["reacquire"]["absent"] == 2 and run["reacquire"]["found"] >= 2
    assert "reacquire" in run["timings_s"]
    # evaluate: the frames absent while the truth has them are lost for every part
    capsys.readouterr()
    assert main(["evaluate", str(out), str(scene), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for pid in ("alice", "bob"):
        absent = [obj["frame"] for obj in lines if obj["people"][pid] == {"absent": True}]
        assert result["extra"]["people"][pid]["absent_when_present"] == len(absent)
        assert all(set(absent) <= set(frames) for frames in result["people"][pid]["lost_parts"].values())


def test_a_person_still_seen_where_estimated_counts_as_in_view(gone):
    """The absent rule's guard (Reacquisition._in_view), on the scene's own masks and truth."""
    from types import SimpleNamespace

    import stratapose
    from stratapose.body.layout import PAPER22_LAYOUT
    from stratapose.tracking.reacquire import Reacquisition

    scene_path, _ = gone
    scene = stratapose.load_scene(scene_path)
    fake = SimpleNamespace(cfg=stratapose.load_config(), scene=scene, ids=["alice", "bob"], layout=PAPER22_LAYOUT)
    rq = Reacquisition(fake)
    truth = _truth(scene_path)
    names = list(truth[2]["people"]["alice"]["joints"])
    joints = np.array([truth[2]["people"]["alice"]["joints"][n] for n in names])
    masks = [cv2.imread(str(scene_path / "masks" / cam.name / "000002.png"), cv2.IMREAD_UNCHANGED)
             for cam in scene.rig]
    assert rq._in_view(joints, [(m == 1).astype(np.uint8) for m in masks])
    assert not rq._in_view(joints, [np.zeros_like(m) for m in masks])
    far = joints + np.array([6.0, 6.0, 0.0])  # estimated where nobody is (outside every view)
    assert not rq._in_view(far, [(m > 0).astype(np.uint8) for m in masks])


def test_reacquire_patience_0_keeps_everyone_tracked(gone, tmp_path):
    scene, config = gone
    off = tmp_path / "off.toml"
    off.write_text(config.read_text().replace(f"reacquire_patience = {PATIENCE}", "reacquire_patience = 0"))
    out = tmp_path / "out"
    assert main(["track", str(scene), "-o", str(out), "--config", str(off), "--no-progress"]) == 0
    assert all("joints" in e for obj in _lines(out) for e in obj["people"].values())
    assert "reacquire" not in json.loads((out / "run.json").read_text())


def test_resume_across_the_absent_span_gives_the_same_poses(gone, short_search, tracked):
    """The library API, stopped inside the absent span and resumed from its checkpoint, gives
    the poses of the uninterrupted ``stratapose track`` run (same seed)."""
    import stratapose

    scene, config = gone
    cfg = stratapose.load_config(config)
    whole = _lines(tracked)
    split = BLANK[0] + PATIENCE + 1  # stop inside the absent span
    with stratapose.Tracker(scene, cfg, seed=3) as tracker:
        first = list(tracker.track(range(0, split + 1)))
        checkpoint = tracker.checkpoint()
    assert checkpoint.frame == split
    assert np.all(checkpoint.state["absent"]), "the checkpoint keeps the absent state"
    assert first[-1].absent == ("alice", "bob") and first[-1].people == {}
    with stratapose.Tracker(scene, cfg, seed=3, resume=checkpoint) as tracker:
        rest = list(tracker.track())
    assert [r.frame for r in first + rest] == [obj["frame"] for obj in whole]
    assert any(r.absent for r in rest) and not rest[-1].absent
    for a, b in zip(first + rest, whole):
        assert a.absent == tuple(pid for pid, e in b["people"].items() if e == {"absent": True})
        assert set(a.people) | set(a.absent) == set(b["people"])
        for pid, pose in a.people.items():
            assert pose.params.tolist() == b["people"][pid]["params"]
            assert pose.joints[:15].tolist() == [b["people"][pid]["joints"][n] for n in b["people"][pid]["joints"]]


# --------------------------------------------------------------------------------------------
# slow: synth --motion exit (25 fps, 226 frames at 320x240: out of every view for about 3 s)
# (at 10 fps the walk in covers 0.2 m a frame, more than the tracker follows at the edge of
# the views with a few cameras seeing part of the person; the search is not what fails there)
# --------------------------------------------------------------------------------------------
def _exit_take(tmp_path: Path, people: int) -> tuple[Path, Path]:
    scene = tmp_path / "exit"
    assert main(["synth", str(scene), "--motion", "exit", "--people", str(people), "--num-frames", "226",
                 "--size", "320x240", "--no-progress"]) == 0
    out = tmp_path / "out"
    assert main(["track", str(scene), "-o", str(out), "--particles", "150", "--no-progress"]) == 0
    return scene, out


@pytest.mark.slow
@pytest.mark.parametrize("people", [1, 2])
def test_exit_take_absent_while_out_and_found_within_10_frames_of_coming_back(tmp_path, people):
    scene, out = _exit_take(tmp_path, people)
    lines = {obj["frame"]: obj for obj in _lines(out)}
    truth = _truth(scene)
    ids = list(truth[0]["people"])
    for pid in ids:
        out_of_view = [f for f, obj in truth.items() if obj["people"][pid].get("absent")]
        gone_from, back = out_of_view[0], out_of_view[-1] + 1
        # absent while out of every view: from at most reacquire_patience frames after the truth
        # (the torso has to be lost that long first) to the end of the span
        patience = DEFAULTS["tracker"]["reacquire_patience"]
        assert all(lines[f]["people"][pid] == {"absent": True} for f in out_of_view if f >= gone_from + patience)
        assert not any(lines[f]["people"][pid].get("absent") for f in range(0, gone_from - 10))
        # picked up within 10 frames of being seen again: the tracked pelvis within 150 mm of the
        # truth, and the person (not someone else) there
        found = None
        for f in range(back, back + 11):
            entry = lines[f]["people"][pid]
            if "joints" in entry and np.linalg.norm(np.subtract(entry["joints"]["pelvis"],
                                                                truth[f]["people"][pid]["joints"]["pelvis"])) < 0.15:
                found = f
                break
        assert found is not None, f"{pid}: not found within 10 frames of frame {back}"
        assert all("joints" in lines[f]["people"][pid] for f in range(found, max(lines) + 1))
        last = max(lines)
        assert np.linalg.norm(np.subtract(lines[last]["people"][pid]["joints"]["pelvis"],
                                          truth[last]["people"][pid]["joints"]["pelvis"])) < 0.15
        for other in ids:
            if other != pid:
                assert np.linalg.norm(np.subtract(lines[found]["people"][pid]["joints"]["pelvis"],
                                                  truth[found]["people"][other]["joints"]["pelvis"])) > 1.0
