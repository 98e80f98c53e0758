"""`stratapose evaluate`: metrics against poses built from the truth plus known offsets.

Expected figures are worked out here from the construction (closed forms or
plain NumPy over the offsets), never by calling the metric code.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cli import main

JOINTS = ["pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
          "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"]
J = {name: i for i, name in enumerate(JOINTS)}
PARTS = ["torso", "l_arm", "r_arm", "l_leg", "r_leg"]
PERSON_KEYS = {"mean_mm", "joints", "worst_frames", "frames_over_150mm", "lost_parts", "longest_lost_run",
               "pck_50", "pck_100", "jitter_mm_s2", "lr_swap_frames"}
NUM_FRAMES = 8          # synth frames 0..7, init frame 0


def _synth(folder: Path, *extra: str) -> Path:
    code = main(["synth", str(folder), "--num-frames", str(NUM_FRAMES), "--cameras", "2", "--size", "160x120",
                 "--no-progress", *extra])
    assert code == 0
    return folder


@pytest.fixture(scope="module")
def scene2(tmp_path_factory) -> Path:
    """Two people walking, 8 frames, 2 cameras, 160x120."""
    return _synth(tmp_path_factory.mktemp("evaluate") / "scene", "--people", "2")


def read_truth(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """frame -> person -> (15, 3) from a jsonl file (NaN for null/missing)."""
    out = {}
    for line in path.read_text().splitlines():
        obj = json.loads(line)
        out[obj["frame"]] = {
            pid: np.array([[np.nan] * 3 if e["joints"].get(n) is None else e["joints"][n] for n in JOINTS], float)
            for pid, e in obj["people"].items()}
    return out


def frame_line(frame: int, people: dict[str, np.ndarray], lost: list[str] | None = None) -> str:
    return json.dumps({"frame": frame, "people": {pid: {
        "joints": {n: [float(v) for v in x[i]] for i, n in enumerate(JOINTS)},
        "params": [0.0] * 22, "confidence": {p: 0.5 for p in PARTS}, "lost": list(lost or [])}
        for pid, x in people.items()}})


def write_poses(out: Path, frames: dict[int, dict[str, np.ndarray]], **kw) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    (out / "poses.jsonl").write_text("".join(frame_line(f, p, **kw) + "\n" for f, p in sorted(frames.items())))
    return out


def write_truth(path: Path, frames: dict[int, dict[str, np.ndarray]]) -> Path:
    lines = []
    for f, people in sorted(frames.items()):
        lines.append(json.dumps({"frame": f, "people": {pid: {"joints": {
            n: None if np.isnan(x[i]).any() else [float(v) for v in x[i]] for i, n in enumerate(JOINTS)}}
            for pid, x in people.items()}}))
    path.write_text("\n".join(lines) + "\n")
    return path


def offsets(rng: np.random.Generator, magnitude_m: np.ndarray | float, shape=(15,)) -> np.ndarray:
    """Random directions scaled to ``magnitude_m`` (broadcast over ``shape``), (*shape, 3)."""
    d = rng.normal(size=(*shape, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return d * np.asarray(magnitude_m)[..., None]


def evaluate_json(capsys, out: Path, scene: Path, *extra: str) -> dict:
    capsys.readouterr()
    code = main(["evaluate", str(out), str(scene), "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def evaluate_fails(capsys, out: Path, scene: Path, *extra: str) -> str:
    capsys.readouterr()
    code = main(["evaluate", str(out), str(scene), *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    return err


# --------------------------------------------------------------------------------------------
def test_uniform_offsets_exact_means_and_init_excluded(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    rng = np.random.default_rng(1)
    poses = {}
    for f, people in truth.items():
        size = {"alice": 0.030, "bob": 0.060} if f != 0 else {"alice": 1.0, "bob": 1.0}   # init frame way off
        poses[f] = {pid: x + offsets(rng, size[pid]) for pid, x in people.items()}
    result = evaluate_json(capsys, write_poses(tmp_path / "out", poses), scene2)

    assert set(result) == {"overall_mm", "people", "extra"}
    assert list(result["people"]) == ["alice", "bob"]
    assert result["overall_mm"] == 45.0          # equal counts: (30 + 60) / 2
    for pid, mm in (("alice", 30.0), ("bob", 60.0)):
        r = result["people"][pid]
        assert set(r) == PERSON_KEYS
        assert r["mean_mm"] == mm
        assert r["joints"] == {n: mm for n in JOINTS}
        assert len(r["worst_frames"]) == 5
        assert all(e == mm and 1 <= f < NUM_FRAMES for f, e in r["worst_frames"])   # never the init frame
        assert r["frames_over_150mm"] == 0
        assert r["lost_parts"] == {p: [] for p in PARTS}
        assert r["longest_lost_run"] == 0
        assert r["pck_100"] == 1.0
        assert r["lr_swap_frames"] == []
    assert result["people"]["alice"]["pck_50"] == 1.0
    assert result["people"]["bob"]["pck_50"] == 0.0
    assert result["extra"]["frames_evaluated"] == NUM_FRAMES - 1
    assert result["extra"]["init_frame"] == 0


def test_lost_parts_runs_and_worst_frames(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    poses = {f: {pid: x.copy() for pid, x in people.items()} for f, people in truth.items()}
    up = np.array([0.0, 0.0, 0.2])
    for f in (3, 4, 5):                                            # left arm 200 mm off: a run of 3
        poses[f]["alice"][[J["l_elbow"], J["l_wrist"]]] += up
    for f in (1, 6):                                               # right leg: two runs of 1
        poses[f]["alice"][[J["r_knee"], J["r_ankle"]]] += up
    poses[2]["bob"] += np.array([0.16, 0.0, 0.0])                  # every joint of bob 160 mm off in frame 2
    poses[0]["alice"][[J["r_elbow"], J["r_wrist"]]] += up          # the init frame does not count
    # the tracker's own lost flag says torso everywhere: ignored, the truth decides
    result = evaluate_json(capsys, write_poses(tmp_path / "out", poses, lost=["torso"]), scene2)

    alice, bob = result["people"]["alice"], result["people"]["bob"]
    assert alice["lost_parts"] == {"torso": [], "l_arm": [3, 4, 5], "r_arm": [], "l_leg": [], "r_leg": [1, 6]}
    assert alice["longest_lost_run"] == 3
    assert result["extra"]["people"]["alice"]["longest_lost_run_part"] == "l_arm"
    per_frame = round(2 * 200.0 / 15, 6)
    assert alice["worst_frames"] == [[1, per_frame], [3, per_frame], [4, per_frame], [5, per_frame],
                                     [6, per_frame]]
    assert alice["frames_over_150mm"] == 0
    n = 15 * (NUM_FRAMES - 1)
    assert alice["mean_mm"] == round(5 * 2 * 200.0 / n, 6)
    assert alice["pck_50"] == (n - 10) / n
    assert alice["joints"]["l_wrist"] == round(3 * 200.0 / (NUM_FRAMES - 1), 6)
    assert alice["joints"]["r_elbow"] == 0.0
    assert bob["lost_parts"] == {p: [2] for p in PARTS}
    assert bob["longest_lost_run"] == 1
    assert bob["frames_over_150mm"] == 1
    assert bob["worst_frames"][0] == [2, 160.0]
    assert result["extra"]["people"]["bob"]["tracker_flagged_lost"]["torso"] == NUM_FRAMES - 1


def test_pck_and_missing_truth_joints(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    rng = np.random.default_rng(7)
    cycle = np.array([0.010, 0.045, 0.055, 0.095, 0.105, 0.140])
    mags = {pid: cycle[rng.integers(0, cycle.size, size=(NUM_FRAMES, 15))] for pid in ("alice", "bob")}
    poses = {f: {pid: x + offsets(rng, mags[pid][f]) for pid, x in people.items()} for f, people in truth.items()}
    # a truth with holes: alice's l_wrist null everywhere, bob's head null in frames 2 and 5
    holey = {f: {pid: x.copy() for pid, x in people.items()} for f, people in truth.items()}
    measured = {pid: np.ones((NUM_FRAMES, 15), bool) for pid in mags}
    for f in holey:
        holey[f]["alice"][J["l_wrist"]] = np.nan
        measured["alice"][f, J["l_wrist"]] = False
    for f in (2, 5):
        holey[f]["bob"][J["head"]] = np.nan
        measured["bob"][f, J["head"]] = False
    truth_file = write_truth(tmp_path / "holey.jsonl", holey)
    result = evaluate_json(capsys, write_poses(tmp_path / "out", poses), scene2, "--truth", str(truth_file))

    all_mm = []
    for pid in ("alice", "bob"):
        m = mags[pid][1:] * 1000.0                                 # init frame 0 excluded
        ok = measured[pid][1:]
        r = result["people"][pid]
        assert r["pck_50"] == pytest.approx(np.count_nonzero(m[ok] <= 50) / ok.sum(), abs=1e-15)
        assert r["pck_100"] == pytest.approx(np.count_nonzero(m[ok] <= 100) / ok.sum(), abs=1e-15)
        assert r["mean_mm"] == pytest.approx(m[ok].mean(), abs=2e-6)
        all_mm.append(m[ok])
        for j, name in enumerate(JOINTS):
            col = m[ok[:, j], j]
            assert r["joints"][name] == (None if col.size == 0 else pytest.approx(col.mean(), abs=2e-6))
    assert result["overall_mm"] == pytest.approx(np.concatenate(all_mm).mean(), abs=2e-6)


def test_left_right_swaps(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    poses = {f: {pid: x.copy() for pid, x in people.items()} for f, people in truth.items()}
    arms_l, arms_r = [J["l_elbow"], J["l_wrist"]], [J["r_elbow"], J["r_wrist"]]
    legs_l, legs_r = [J["l_knee"], J["l_ankle"]], [J["r_knee"], J["r_ankle"]]
    a = poses[4]["alice"]
    a[arms_l + arms_r] = truth[4]["alice"][arms_r + arms_l]        # arms swapped in frame 4
    b = poses[6]["alice"]
    b[legs_l + legs_r] = truth[6]["alice"][legs_r + legs_l] + 0.01  # legs swapped (and 17 mm off) in frame 6
    poses[2]["alice"][arms_l] += np.array([0.0, 0.0, 0.25])        # an arm lost, not swapped
    poses[3]["bob"][arms_l + arms_r] = truth[3]["bob"][arms_r + arms_l]
    result = evaluate_json(capsys, write_poses(tmp_path / "out", poses), scene2)
    assert result["people"]["alice"]["lr_swap_frames"] == [4, 6]
    assert result["extra"]["people"]["alice"]["lr_swaps"] == {"arms": [4], "legs": [6]}
    assert result["people"]["bob"]["lr_swap_frames"] == [3]
    assert result["people"]["alice"]["lost_parts"]["l_arm"] == [2, 4]   # a swap loses both arms as well
    assert result["people"]["alice"]["lost_parts"]["r_arm"] == [4]


def test_jitter_constant_velocity_and_acceleration(tmp_path, capsys):
    scene = _synth(tmp_path / "scene", "--fps", "10")              # dt = 0.1 s, read from the scene
    init = read_truth(scene / "groundtruth.jsonl")[0]["alice"]
    rng = np.random.default_rng(3)
    v = rng.normal(scale=0.5, size=(15, 3))                        # m/s, one velocity per joint
    acc = rng.normal(scale=2.0, size=(15, 3))                      # m/s^2, one acceleration per joint
    t = {f: f / 10.0 for f in range(NUM_FRAMES)}
    steady = {f: {"alice": init + v * t[f]} for f in t}
    accelerating = {f: {"alice": init + v * t[f] + 0.5 * acc * t[f] ** 2} for f in t}
    truth_file = write_truth(tmp_path / "truth.jsonl", accelerating)
    want = np.linalg.norm(acc, axis=1).mean() * 1000.0             # mm/s^2

    result = evaluate_json(capsys, write_poses(tmp_path / "a", steady), scene, "--truth", str(truth_file))
    assert result["people"]["alice"]["jitter_mm_s2"] == 0.0
    assert result["extra"]["people"]["alice"]["truth_jitter_mm_s2"] == pytest.approx(want, rel=1e-9)
    result = evaluate_json(capsys, write_poses(tmp_path / "b", accelerating), scene, "--truth", str(truth_file))
    assert result["people"]["alice"]["jitter_mm_s2"] == pytest.approx(want, rel=1e-9)
    assert result["people"]["alice"]["mean_mm"] == 0.0


def test_truth_override(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    out = write_poses(tmp_path / "out", truth)
    assert evaluate_json(capsys, out, scene2)["overall_mm"] == 0.0
    shifted = {f: {pid: x + np.array([0.0, 0.05, 0.0]) for pid, x in p.items()} for f, p in truth.items()}
    other = write_truth(tmp_path / "other.jsonl", shifted)
    result = evaluate_json(capsys, out, scene2, "--truth", str(other))
    assert result["overall_mm"] == 50.0
    assert result["extra"]["truth"] == str(other)


def test_frames_without_truth_are_skipped_and_reported(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    rng = np.random.default_rng(5)
    poses = {f: {pid: x + offsets(rng, 0.03 if f < 5 else 1.0) for pid, x in p.items()} for f, p in truth.items()}
    out = write_poses(tmp_path / "out", poses)
    part = write_truth(tmp_path / "part.jsonl", {f: p for f, p in truth.items() if f < 5})
    result = evaluate_json(capsys, out, scene2, "--truth", str(part))
    assert result["overall_mm"] == 30.0
    assert result["extra"]["frames_without_truth"] == [5, 6, 7]
    capsys.readouterr()
    assert main(["evaluate", str(out), str(scene2), "--truth", str(part)]) == 0
    text = capsys.readouterr().out
    assert "skipped 3 frames" in text and "4 frames evaluated" in text
    assert "alice" in text and "bob" in text and "30.0" in text


def test_absent_frames_of_the_tracker_and_the_truth_are_counted(scene2, tmp_path, capsys):
    """Conventions: a tracker line may report a person ``{"absent": true}`` (no joints).
    Where the truth has the person, every part counts lost there; where both say absent,
    nothing is lost; where only the truth says absent, nothing is compared."""
    truth = read_truth(scene2 / "groundtruth.jsonl")
    tracker_absent = {"alice": {2, 3, 4}, "bob": {5, 6, 7}}
    truth_absent = {"alice": {3, 4, 5}, "bob": set()}
    off = {"alice": 0.0, "bob": 0.030}
    rng = np.random.default_rng(3)
    lines, truth_lines = [], []
    for f in sorted(truth):
        people, true_people = {}, {}
        for pid, x in truth[f].items():
            if f in tracker_absent[pid]:
                people[pid] = {"absent": True}
            else:
                y = x + offsets(rng, off[pid])
                people[pid] = {"joints": {n: [float(v) for v in y[i]] for i, n in enumerate(JOINTS)},
                               "params": [0.0] * 22, "confidence": {p: 0.5 for p in PARTS}, "lost": []}
            true_people[pid] = {"absent": True} if f in truth_absent[pid] else {
                "joints": {n: [float(v) for v in x[i]] for i, n in enumerate(JOINTS)}}
        lines.append(json.dumps({"frame": f, "people": people}))
        truth_lines.append(json.dumps({"frame": f, "people": true_people}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "poses.jsonl").write_text("\n".join(lines) + "\n")
    (tmp_path / "truth.jsonl").write_text("\n".join(truth_lines) + "\n")
    result = evaluate_json(capsys, out, scene2, "--truth", str(tmp_path / "truth.jsonl"))
    alice, bob = result["people"]["alice"], result["people"]["bob"]
    # alice: frame 2 tracker absent, truth present -> lost; 3, 4 both absent; 5 truth absent only
    assert alice["lost_parts"] == {p: [2] for p in PARTS}
    assert alice["longest_lost_run"] == 1
    assert alice["mean_mm"] == 0.0 and alice["frames_over_150mm"] == 0
    assert result["extra"]["people"]["alice"]["frames_evaluated"] == 3  # frames 1, 6, 7 measured
    assert {k: result["extra"]["people"]["alice"][k] for k in
            ("absent_frames", "absent_when_present", "present_when_absent", "truth_absent_frames")} == {
        "absent_frames": 3, "absent_when_present": 1, "present_when_absent": 1, "truth_absent_frames": 3}
    # bob: absent for the last three frames while the truth has him: a lost run of 3 for every part,
    # but not measured (his error stays that of the frames tracked, which are none over 150 mm)
    assert bob["lost_parts"] == {p: [5, 6, 7] for p in PARTS}
    assert bob["longest_lost_run"] == 3
    assert bob["mean_mm"] == 30.0 and bob["frames_over_150mm"] == 0
    assert bob["worst_frames"] and all(f < 5 for f, _ in bob["worst_frames"])
    assert result["extra"]["people"]["bob"]["absent_when_present"] == 3
    assert result["extra"]["people"]["bob"]["present_when_absent"] == 0
    capsys.readouterr()
    assert main(["evaluate", str(out), str(scene2), "--truth", str(tmp_path / "truth.jsonl")]) == 0
    text = capsys.readouterr().out
    assert "frames absent (tracker)" in text and "of them truth present" in text


# --------------------------------------------------------------------------------------------
# bad input: exit 2, the file named
# --------------------------------------------------------------------------------------------
def test_missing_poses(scene2, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert str(tmp_path / "empty" / "poses.jsonl") in evaluate_fails(capsys, tmp_path / "empty", scene2)
    assert str(tmp_path / "nowhere" / "poses.jsonl") in evaluate_fails(capsys, tmp_path / "nowhere", scene2)


@pytest.mark.parametrize("damage, line", [("truncate", NUM_FRAMES), ("garbage", 3), ("drop_bob", 5),
                                          ("null_joint", 6)])
def test_bad_poses_line_is_named(scene2, tmp_path, capsys, damage, line):
    out = write_poses(tmp_path / "out", read_truth(scene2 / "groundtruth.jsonl"))
    path = out / "poses.jsonl"
    lines = path.read_text().splitlines()
    if damage == "truncate":
        lines[-1] = lines[-1][: len(lines[-1]) // 2]
    elif damage == "garbage":
        lines[2] = "{not json"
    elif damage == "drop_bob":
        obj = json.loads(lines[4])
        del obj["people"]["bob"]
        lines[4] = json.dumps(obj)
    else:
        obj = json.loads(lines[5])
        obj["people"]["alice"]["joints"]["l_knee"] = None
        lines[5] = json.dumps(obj)
    path.write_text("\n".join(lines) + ("" if damage == "truncate" else "\n"))
    err = evaluate_fails(capsys, out, scene2)
    assert f"{path}: line {line}" in err
    if damage == "drop_bob":
        assert "bob" in err
    if damage == "null_joint":
        assert "l_knee" in err


def test_no_overlapping_frames(scene2, tmp_path, capsys):
    truth = read_truth(scene2 / "groundtruth.jsonl")
    out = write_poses(tmp_path / "out", truth)
    later = write_truth(tmp_path / "later.jsonl", {f + 100: p for f, p in truth.items()})
    err = evaluate_fails(capsys, out, scene2, "--truth", str(later))
    assert str(later) in err and str(out / "poses.jsonl") in err
    only_init = write_poses(tmp_path / "init_only", {0: truth[0]})
    assert str(only_init / "poses.jsonl") in evaluate_fails(capsys, only_init, scene2)


def test_missing_truth(scene2, tmp_path, capsys):
    out = write_poses(tmp_path / "out", read_truth(scene2 / "groundtruth.jsonl"))
    assert str(tmp_path / "nope.jsonl") in evaluate_fails(capsys, out, scene2, "--truth", str(tmp_path / "nope.jsonl"))
    bare = tmp_path / "bare"
    shutil.copytree(scene2, bare)
    (bare / "groundtruth.jsonl").unlink()
    assert str(bare / "groundtruth.jsonl") in evaluate_fails(capsys, out, bare)


# --------------------------------------------------------------------------------------------
# plot
# --------------------------------------------------------------------------------------------
def test_plot_png(scene2, tmp_path, capsys):
    """evaluate --plot writes the figure of `stratapose plot OUT SCENE` (its content is checked in
    tests/test_plot_figure.py)."""
    from stratapose.evaluation.plot import THRESHOLD_COLOUR

    truth = read_truth(scene2 / "groundtruth.jsonl")
    poses = {f: {pid: x + 0.03 for pid, x in p.items()} for f, p in truth.items()}
    poses[4]["alice"][[J["l_elbow"], J["l_wrist"]]] += 0.3
    out = write_poses(tmp_path / "out", poses)
    png = tmp_path / "error.png"
    result = evaluate_json(capsys, out, scene2, "--plot", str(png))
    assert result["people"]["alice"]["lost_parts"]["l_arm"] == [4]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    same = tmp_path / "plot.png"
    assert main(["plot", str(out), str(scene2), "-o", str(same)]) == 0
    capsys.readouterr()
    img = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert np.array_equal(img, cv2.imread(str(same), cv2.IMREAD_COLOR))
    # the 150 mm threshold of each person's error panel: rows with many separate dashes
    red = (np.abs(img.astype(int) - THRESHOLD_COLOUR).sum(axis=2) < 30)
    dashed = [y for y in range(img.shape[0]) if np.count_nonzero(np.diff(red[y].astype(int)) == 1) > 20]
    assert dashed
    assert evaluate_fails(capsys, out, scene2, "--plot", str(tmp_path / "no" / "dir" / "p.png"))


# --------------------------------------------------------------------------------------------
# building blocks against brute force
# --------------------------------------------------------------------------------------------
def test_longest_run_matches_brute_force():
    from stratapose.evaluation.metrics import longest_run

    rng = np.random.default_rng(11)
    for _ in range(200):
        frames = np.cumsum(rng.integers(1, 3, size=rng.integers(1, 30)))   # gaps of 2 break runs
        mask = rng.random(frames.size) < 0.6
        best = run = 0
        prev = None
        for f, m in zip(frames, mask):
            run = (run + 1 if prev is not None and f == prev + 1 else 1) if m else 0
            prev = f if m else None
            best = max(best, run)
        assert longest_run(frames, mask) == best


def test_acceleration_matches_np_diff():
    from stratapose.evaluation.metrics import acceleration_mm_s2

    rng = np.random.default_rng(2)
    pos = rng.normal(size=(9, 15, 3))
    frames = np.array([0, 1, 2, 3, 5, 6, 7, 8, 9])                # a gap at 4: 3 and 5 are not neighbours
    got = acceleration_mm_s2(pos, frames, 25.0)
    a = np.diff(pos[:4], n=2, axis=0)
    b = np.diff(pos[4:], n=2, axis=0)
    want = np.linalg.norm(np.concatenate([a, b]), axis=-1) * 25.0 ** 2 * 1000.0
    np.testing.assert_allclose(got, want, rtol=1e-12)
