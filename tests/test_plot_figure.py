"""`stratapose plot`: one block per person; the error curve where known offsets put it, the
flagged frames shaded, absent frames grey. The poses are the truth plus offsets chosen here,
so every expected value is worked out from the construction."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.cli import main
from take_helpers import COLOURS, poses_line, read_truth, synth_scene, write_poses

FRAMES = 8
ERROR_COLOUR = (180, 119, 31)        # the error line (BGR), as the figure documents
FLAGGED = {3: ["l_arm"], 4: ["l_arm", "torso"]}   # alice
ABSENT = (5, "bob")


def alice_error_mm(f: int) -> float:
    return 10.0 * f                   # every joint moved 1 cm per frame along x


def bob_error_mm(f: int) -> float:
    return 200.0 - 20.0 * f           # every joint moved along y


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    root = tmp_path_factory.mktemp("plot")
    scene = synth_scene(root / "scene", people=2, frames=FRAMES, cameras=2, size="160x120")
    truth = read_truth(scene)
    lines = []
    for f in range(FRAMES):
        people = {}
        for pid, t in truth[f].items():
            if (f, pid) == ABSENT:
                people[pid] = {"absent": True}
                continue
            if pid == "alice":
                joints = t + [alice_error_mm(f) / 1000.0, 0, 0]
            else:
                joints = t + [0, bob_error_mm(f) / 1000.0, 0]
            people[pid] = {"joints": joints, "confidence": [0.5, 0.4, 0.3, 0.2, 0.1],
                           "lost": FLAGGED.get(f, []) if pid == "alice" else []}
        lines.append(poses_line(f, people))
    return {"scene": scene, "out": write_poses(root / "out", lines), "root": root}


def _has(img, xy, colour, radius=2, tol=40) -> bool:
    x, y = int(round(xy[0])), int(round(xy[1]))
    patch = img[y - radius:y + radius + 1, x - radius:x + radius + 1].astype(int)
    return bool((np.abs(patch - colour).max(axis=2) <= tol).any())


def test_blocks_error_curve_and_shading(take, tmp_path, capsys):
    from stratapose.evaluation.figure import write_take_plot
    from stratapose.evaluation.plot import GREY_SPAN_COLOUR, SPAN_COLOUR

    png = tmp_path / "plot.png"
    assert main(["plot", str(take["out"]), str(take["scene"]), "-o", str(png)]) == 0
    assert "2 people: alice, bob" in capsys.readouterr().out
    fig = write_take_plot(take["out"], tmp_path / "again.png", scene=take["scene"])
    img = cv2.imread(str(png))
    assert np.array_equal(img, fig.image)
    # one block per person, in the scene's order, each headed by a swatch of the person's colour
    assert list(fig.blocks) == ["alice", "bob"]
    for k, (pid, (y0, y1)) in enumerate(fig.blocks.items()):
        head = img[y0:y0 + 40]
        assert (np.abs(head.astype(int) - COLOURS[k]).max(axis=2) == 0).sum() > 200
        for panel in ("position", "height", "confidence", "error"):
            area = fig.areas[(pid, panel)]
            assert y0 <= area.y0 < area.y1 <= y1
    # the error curve passes through the known errors; the init frame (0) is left out
    for pid, err in (("alice", alice_error_mm), ("bob", bob_error_mm)):
        area = fig.areas[(pid, "error")]
        for f in range(1, FRAMES):
            on = _has(img, area.to_pixel(f, err(f)), ERROR_COLOUR)
            off = _has(img, area.to_pixel(f, err(f) + 40.0), ERROR_COLOUR, radius=1)
            if (f, pid) == ABSENT:
                assert not on
                continue
            assert on and not off, (pid, f)
        assert not _has(img, area.to_pixel(0, err(0)), ERROR_COLOUR, radius=1)
    # alice's flagged frames are shaded on her confidence panel (above the lines, at 0.95), others not
    area = fig.areas[("alice", "confidence")]
    for f in range(1, FRAMES - 1):    # the first and last frames are on the axes' frame
        x, y = np.rint(area.to_pixel(f + 0.25, 0.95)).astype(int)   # off the frame's grid line
        expected = SPAN_COLOUR if f in FLAGGED else (255, 255, 255)
        assert tuple(int(c) for c in img[y, x]) == tuple(expected), f
    # bob's absent frame is grey on every panel of his; his other frames are not
    for panel in ("position", "confidence", "error"):
        area = fig.areas[("bob", panel)]
        f, _ = ABSENT
        high = area.values[0] + 0.97 * (area.values[1] - area.values[0])
        x, y = np.rint(area.to_pixel(f + 0.25, high)).astype(int)
        assert tuple(int(c) for c in img[y, x]) == GREY_SPAN_COLOUR, panel
        x, y = np.rint(area.to_pixel(1.25, high)).astype(int)
        assert tuple(int(c) for c in img[y, x]) != GREY_SPAN_COLOUR


def test_pelvis_trajectory_is_drawn(take, tmp_path):
    from stratapose.evaluation.figure import write_take_plot
    from stratapose.evaluation.plot import PALETTE

    fig = write_take_plot(take["out"], tmp_path / "p.png", scene=take["scene"])
    truth = read_truth(take["scene"])
    area = fig.areas[("alice", "position")]
    for f in range(FRAMES):
        pelvis = truth[f]["alice"][0] + [alice_error_mm(f) / 1000.0, 0, 0]
        for axis in range(3):
            assert _has(fig.image, area.to_pixel(f, pelvis[axis]), PALETTE[axis]), (f, axis)


def test_without_scene(take, tmp_path, capsys):
    from stratapose.evaluation.figure import write_take_plot

    png = tmp_path / "bare.png"
    assert main(["plot", str(take["out"]), "-o", str(png)]) == 0
    capsys.readouterr()
    fig = write_take_plot(take["out"], tmp_path / "b.png")
    assert list(fig.blocks) == ["alice", "bob"]
    area = fig.areas[("alice", "error")]
    region = fig.image[area.y0 + 2:area.y1 - 1, area.x0 + 2:area.x1 - 1].astype(int)
    assert (np.abs(region - ERROR_COLOUR).max(axis=2) <= 40).sum() == 0          # no truth: no curve
    assert (region.max(axis=2) < 200).sum() > 100                                  # but a note


@pytest.mark.parametrize("argv, message", [
    (["{missing}", "-o", "{tmp}/p.png"], "the tracker output folder does not exist"),
    (["{out}", "-o", "{tmp}/p.jpg"], "the plot is written as .png"),
    (["{out}", "-o", "{tmp}/no/dir/p.png"], "does not exist"),
    (["{out}", "-o", "{tmp}/p.png", "--width", "100"], "--width must be at least 800"),
    (["{out}", "{scene}", "-o", "{tmp}/p.png", "--truth", "{tmp}/nope.jsonl"], "truth file does not exist"),
    (["{bad}", "{scene}", "-o", "{tmp}/p.png"], "people.carol: not a person of the scene"),
])
def test_bad_inputs_exit_2(take, tmp_path, capsys, argv, message):
    bad = write_poses(tmp_path / "bad", [poses_line(0, {"carol": {"joints": np.zeros((15, 3)),
                                                                  "confidence": [0.5] * 5}})])
    subs = {"{missing}": str(tmp_path / "nope"), "{out}": str(take["out"]), "{scene}": str(take["scene"]),
            "{tmp}": str(tmp_path), "{bad}": str(bad)}
    args = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        args.append(a)
    assert main(["plot", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stratapose plot: error:") and message in err, err
    assert not list(tmp_path.glob("*.png"))
