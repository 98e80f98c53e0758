"""TRC and C3D exports read back by independent readers: C3D by ``c3d`` and ``ezc3d``, TRC
by ``pyomeca`` and by a reader written here from the format's description (tab-separated:
five header lines, a blank line, then ``Frame#``, ``Time`` and X/Y/Z per marker). Values
within 0.1 mm of poses.jsonl; absent frames are missing samples (empty cells, residual -1).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from export_helpers import JOINTS15, read_poses, tracked_take, with_absent, z_up_to_y_up
from stratapose.cli import main

TOL_M = 1e-4
ABSENT = {"bob": [3, 4], "alice": [0]}


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    scene, out = tracked_take(tmp_path_factory)
    gappy = with_absent(out, tmp_path_factory.mktemp("gappy") / "track", ABSENT)
    return out, gappy


def expected(out, pid: str) -> np.ndarray:
    """(F, 15, 3) world metres, NaN where the gappy copy says absent."""
    _, joints = read_poses(out / "poses.jsonl")
    j = joints[pid].copy()
    j[ABSENT.get(pid, [])] = np.nan
    return j


def read_trc_by_hand(path):
    """Header dict, marker names, Frame# (F,), Time (F,), data (F, M, 3) NaN where empty."""
    lines = path.read_text().split("\n")
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    names = [c for c in lines[3].split("\t")[2:] if c]
    axes = lines[4].split("\t")
    assert axes[:2] == ["", ""] and axes[2:5] == ["X1", "Y1", "Z1"]
    rows = [r.split("\t") for r in lines[5:] if r.strip()]
    frame = np.array([int(r[0]) for r in rows])
    time = np.array([float(r[1]) for r in rows])
    data = np.array([[float(c) if c else np.nan for c in r[2:]] for r in rows]).reshape(len(rows), len(names), 3)
    return header, names, frame, time, data


@pytest.fixture(scope="module")
def trc(take, tmp_path_factory):
    _, gappy = take
    dest = tmp_path_factory.mktemp("trc") / "trc"
    assert main(["export", str(gappy), "--format", "trc", "-o", str(dest)]) == 0
    return dest


@pytest.fixture(scope="module")
def c3d_dir(take, tmp_path_factory):
    _, gappy = take
    dest = tmp_path_factory.mktemp("c3d") / "c3d"
    assert main(["export", str(gappy), "--format", "c3d", "-o", str(dest)]) == 0
    return dest


def test_trc_by_hand(take, trc):
    out, _ = take
    for pid in ("alice", "bob"):
        header, names, frame, time, data = read_trc_by_hand(trc / f"{pid}.trc")
        assert names == list(JOINTS15)
        assert float(header["DataRate"]) == 25.0 and header["Units"] == "m"
        assert int(header["NumFrames"]) == 8 and int(header["NumMarkers"]) == 15
        assert frame.tolist() == list(range(1, 9))
        np.testing.assert_allclose(time, np.arange(8) / 25.0)
        want = z_up_to_y_up(expected(out, pid))
        assert np.array_equal(np.isnan(data), np.isnan(want))
        assert np.nanmax(np.abs(data - want)) < TOL_M


def test_trc_by_pyomeca(take, trc):
    pyomeca = pytest.importorskip("pyomeca", reason="pyomeca is not installed (it is in the test extra: "
                                  'pip install ".[test]")')
    out, _ = take
    for pid in ("alice", "bob"):
        m = pyomeca.Markers.from_trc(str(trc / f"{pid}.trc"), pandas_kwargs={"sep": "\t"})
        assert list(m.channel.values) == list(JOINTS15)
        assert m.attrs["rate"] == 25.0
        got = np.moveaxis(m.values[:3], [0, 1, 2], [2, 1, 0])  # (xyz, channel, time) -> (time, channel, xyz)
        want = z_up_to_y_up(expected(out, pid))
        assert np.array_equal(np.isnan(got), np.isnan(want))
        assert np.nanmax(np.abs(got - want)) < TOL_M


def test_c3d_by_c3d(take, c3d_dir):
    c3d = pytest.importorskip("c3d")
    out, _ = take
    for pid in ("alice", "bob"):
        with open(c3d_dir / f"{pid}.c3d", "rb") as fh, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "No analog data found in file."
            reader = c3d.Reader(fh)
            assert [s.strip() for s in reader.point_labels] == list(JOINTS15)
            assert reader.point_rate == 25.0
            assert reader.get("POINT:UNITS").string_value.strip() == "mm"
            assert reader.first_frame == 1  # scene frame 0
            frames = list(reader.read_frames())
        assert len(frames) == 8
        want = 1000.0 * expected(out, pid)  # Z-up millimetres: the scene's world frame
        for k, (_, points, _) in enumerate(frames):
            missing = np.isnan(want[k, :, 0])
            assert np.array_equal(points[:, 3] == -1, missing)
            assert np.all(np.abs(points[~missing, :3] - want[k, ~missing]) < 1000.0 * TOL_M)


def test_c3d_by_ezc3d(take, c3d_dir):
    ezc3d = pytest.importorskip("ezc3d")
    out, _ = take
    for pid in ("alice", "bob"):
        c = ezc3d.c3d(str(c3d_dir / f"{pid}.c3d"))
        point = c["parameters"]["POINT"]
        assert [s.strip() for s in point["LABELS"]["value"]] == list(JOINTS15)
        assert point["RATE"]["value"][0] == 25.0 and point["UNITS"]["value"] == ["mm"]
        got = np.moveaxis(c["data"]["points"][:3], [0, 1, 2], [2, 1, 0])
        residual = c["data"]["meta_points"]["residuals"][0].T  # (frame, point)
        want = 1000.0 * expected(out, pid)
        missing = np.isnan(want[..., 0])
        assert np.array_equal(residual < 0, missing)
        assert np.abs(got[~missing] - want[~missing]).max() < 1000.0 * TOL_M
