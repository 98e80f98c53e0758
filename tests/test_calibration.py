"""Calibration readers and writers on small files written here; bad files give errors naming file and camera."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cameras.calibration.anipose import read_anipose, write_anipose
from stratapose.cameras.calibration.easymocap import read_easymocap
from stratapose.cameras.calibration.load import detect_format, load_calibration
from stratapose.cameras.calibration.panoptic import read_panoptic
from stratapose.cameras.calibration.surrey import read_surrey
from stratapose.cameras.camera import Camera
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError


def random_camera(rng: np.random.Generator, name: str, from_rvec: bool = True) -> Camera:
    w, h = int(rng.integers(320, 2000)), int(rng.integers(240, 2000))
    f = rng.uniform(400, 2000)
    K = np.array([[f, 0, w / 2 + rng.normal()], [0, f * 1.01, h / 2 + rng.normal()], [0, 0, 1]])
    dist = rng.normal(size=5) * [0.1, 0.05, 1e-3, 1e-3, 0.01]
    rvec, t = rng.normal(size=3), rng.normal(size=3)
    if from_rvec:
        return Camera.from_rvec(name, (w, h), K, dist, rvec, t)
    return Camera(name, (w, h), K, dist, cv2.Rodrigues(rvec)[0], t)


def assert_same_camera(a: Camera, b: Camera, atol: float = 0.0) -> None:
    assert a.name == b.name and a.size == b.size
    for key in ("K", "dist", "R", "t"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=atol, err_msg=key)


# -- anipose --------------------------------------------------------------------------------------
ANIPOSE = """\
[cam_01]
name = "front"
size = [ 1088.0, 1920.0]
matrix = [ [ 1681.25, 0.0, 532.75], [ 0.0, 1681.0, 948.5], [ 0.0, 0.0, 1.0]]
distortions = [ -0.0007, 0.0021, 9.5e-06, 1.07e-05]
rotation = [ 1.68, 1.04, -0.41]
translation = [ 0.32, 0.95, 2.89]
fisheye = false

[cam_02]
name = "side"
size = [ 1920, 1080]
matrix = [ [ 1500.0, 0.0, 960.0], [ 0.0, 1490.0, 540.0], [ 0.0, 0.0, 1.0]]
distortions = [ -0.2, 0.1, 0.001, -0.002, 0.01]
rotation = [ 0.8, -2.2, 1.3]
translation = [ -0.79, 0.32, 4.35]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


def test_read_anipose_matches_an_independent_parse(tmp_path):
    path = tmp_path / "calib.toml"
    path.write_text(ANIPOSE)
    rig = read_anipose(path)
    data = tomllib.loads(ANIPOSE)
    assert rig.names == ("front", "side")
    for cam, key in zip(rig, ["cam_01", "cam_02"]):
        table = data[key]
        assert cam.size == tuple(int(v) for v in table["size"])
        np.testing.assert_array_equal(cam.K, table["matrix"])
        np.testing.assert_array_equal(cam.dist, (table["distortions"] + [0.0])[:5])
        np.testing.assert_array_equal(cam.R, cv2.Rodrigues(np.array(table["rotation"]))[0])
        np.testing.assert_array_equal(cam.t, table["translation"])


def test_anipose_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    rig = CameraRig([random_camera(rng, n) for n in ["a", "b c", "ü-1", "metadata", "cam_0"]])
    first, second = tmp_path / "one.toml", tmp_path / "two.toml"
    write_anipose(rig, first)
    back = read_anipose(first)
    assert back.names == rig.names
    for a, b in zip(rig, back):
        assert_same_camera(a, b)  # bit for bit
        np.testing.assert_array_equal(a.rvec, b.rvec)
    write_anipose(back, second)
    assert first.read_bytes() == second.read_bytes()
    # what was written is what the format says (independent parse)
    data = tomllib.loads(first.read_text(encoding="utf-8"))
    tables = [v for k, v in data.items() if k != "metadata"]
    assert [t["name"] for t in tables] == list(rig.names)
    np.testing.assert_array_equal(cv2.Rodrigues(np.array(tables[2]["rotation"]))[0], rig[2].R)


def test_anipose_write_of_matrix_cameras_is_close(tmp_path):
    rng = np.random.default_rng(2)
    rig = CameraRig([random_camera(rng, f"m{i}", from_rvec=False) for i in range(3)])
    write_anipose(rig, tmp_path / "c.toml")
    for a, b in zip(rig, read_anipose(tmp_path / "c.toml")):
        assert_same_camera(a, b, atol=1e-14)


def _mutate(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


SIDE_MATRIX = "matrix = [ [ 1500.0, 0.0, 960.0], [ 0.0, 1490.0, 540.0], [ 0.0, 0.0, 1.0]]\n"
BAD_ANIPOSE = {  # case: (old text, new text, expected in the message)
    "missing key": (SIDE_MATRIX, "", "missing key(s) ['matrix']"),
    "wrong shape": (
        SIDE_MATRIX,
        "matrix = [ [ 1500.0, 0.0, 960.0], [ 0.0, 1490.0, 540.0]]\n",
        "matrix must have shape (3, 3)",
    ),
    "NaN": ("translation = [ -0.79, 0.32, 4.35]", "translation = [ nan, 0.32, 4.35]", "translation has non-finite"),
    "focal zero": ("[ 1500.0, 0.0, 960.0]", "[ 0.0, 0.0, 960.0]", "focal lengths must be positive"),
    "focal negative": ("[ 0.0, 1490.0, 540.0]", "[ 0.0, -1490.0, 540.0]", "fy=-1490.0"),
    "fisheye": ("fisheye = false\n\n[metadata]", "fisheye = true\n\n[metadata]", "fisheye"),
    "not a number": (
        "rotation = [ 0.8, -2.2, 1.3]",
        'rotation = [ "0.8", -2.2, 1.3]',
        "rotation: '0.8' is not a number",
    ),
    "boolean": ("rotation = [ 0.8, -2.2, 1.3]", "rotation = [ true, -2.2, 1.3]", "True is not a number"),
    "distortion count": ("[ -0.2, 0.1, 0.001, -0.002, 0.01]", "[ -0.2, 0.1, 0.001]", "distortions must have shape"),
    "size not integral": ("size = [ 1920, 1080]", "size = [ 1920.5, 1080]", "size must be two positive integers"),
    "size non-positive": ("size = [ 1920, 1080]", "size = [ 1920, 0]", "size must be two positive integers"),
    "skew": ("[ 1500.0, 0.0, 960.0]", "[ 1500.0, 2.0, 960.0]", "no skew"),
}


@pytest.mark.parametrize("case", sorted(BAD_ANIPOSE))
def test_bad_anipose_names_file_and_camera(tmp_path, case):
    path = tmp_path / "bad.toml"
    old, new, expected = BAD_ANIPOSE[case]
    path.write_text(_mutate(ANIPOSE, old, new))
    with pytest.raises(CalibrationError) as info:
        load_calibration(path)
    message = str(info.value)
    assert str(path) in message and "'side'" in message and expected in message, message


@pytest.mark.parametrize(
    "text", ["this is ] not toml [[", "", "[metadata]\nerror = 0.0\n", "x = 1\n", b"\xff\xfe\x00garbage"]
)
def test_garbage_anipose_names_file(tmp_path, text):
    path = tmp_path / "garbage.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(CalibrationError, match="garbage.toml"):
        read_anipose(path)


def test_duplicate_names_are_an_error(tmp_path):
    path = tmp_path / "dup.toml"
    path.write_text(_mutate(ANIPOSE, 'name = "side"', 'name = "front"'))
    with pytest.raises(CalibrationError, match=r"dup\.toml.*'front'.*more than once"):
        read_anipose(path)


# -- EasyMocap ------------------------------------------------------------------------------------
def write_easymocap(folder: Path, rig: CameraRig, rotation: str = "R") -> tuple[Path, Path]:
    """Write intri.yml / extri.yml with cv2.FileStorage, as EasyMocap lays them out."""
    intri, extri = folder / "intri.yml", folder / "extri.yml"
    for path in (intri, extri):
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.startWriteStruct("names", cv2.FILE_NODE_SEQ)
        for name in rig.names:
            fs.write("", name)
        fs.endWriteStruct()
        for cam in rig:
            n = cam.name
            if path is intri:
                fs.write(f"K_{n}", np.asarray(cam.K))
                fs.write(f"dist_{n}", np.asarray(cam.dist)[None])
                fs.write(f"H_{n}", cam.size[1])
                fs.write(f"W_{n}", cam.size[0])
            else:
                if rotation in ("R", "both"):
                    fs.write(f"R_{n}", np.asarray(cam.rvec)[:, None])
                if rotation in ("Rot", "both"):
                    fs.write(f"Rot_{n}", np.asarray(cam.R))
                fs.write(f"T_{n}", np.asarray(cam.t)[:, None])
        fs.release()
    return intri, extri


@pytest.mark.parametrize("rotation", ["R", "Rot", "both"])
def test_easymocap_round_trip(tmp_path, rotation):
    rng = np.random.default_rng(3)
    rig = CameraRig([random_camera(rng, n) for n in ["01", "02", "cam_b"]])
    intri, extri = write_easymocap(tmp_path, rig, rotation)
    back = read_easymocap(intri, extri)
    assert back.names == ("01", "02", "cam_b")
    for a, b in zip(rig, back):
        # FileStorage keeps 17 digits; a matrix rotation is re-orthonormalised (1e-16 changes)
        assert_same_camera(a, b, atol=0.0 if rotation != "Rot" else 1e-14)
    assert load_calibration([extri, intri]) == back  # order by file name, format detected


def _edit(path: Path, old: str, new: str) -> None:
    path.write_text(_mutate(path.read_text(), old, new))


def _rot_entry(R: np.ndarray) -> str:
    return ", ".join(repr(v) for v in R.reshape(-1).tolist())


BAD_EASYMOCAP = {  # case: expected in the message
    "missing K": "missing key 'K_c2'",
    "missing size": "missing key 'H_c2'",
    "K shape": "K_c2 must be 3x3",
    "dist count": "dist_c2 must be",
    "NaN": "T_c2 has non-finite",
    "not a number": "T_c2 is not a valid !!opencv-matrix",
    "Rot not orthonormal": "Rot_c2 is not a rotation",
    "R and Rot disagree": "R_c2 (Rodrigues) and Rot_c2 (matrix) disagree",
    "missing rotation": "missing key 'R_c2' (or 'Rot_c2')",
    "garbage": "not a readable OpenCV FileStorage",
}


@pytest.mark.parametrize("case", sorted(BAD_EASYMOCAP))
def test_bad_easymocap_names_file_and_camera(tmp_path, case):
    rng = np.random.default_rng(4)
    rig = CameraRig([random_camera(rng, "c1"), random_camera(rng, "c2")])
    intri, extri = write_easymocap(tmp_path, rig, "Rot" if case == "Rot not orthonormal" else "both")
    target = intri
    if case == "missing size":
        _edit(intri, "H_c2:", "Hx_c2:")
    elif case == "missing K":
        _edit(intri, "K_c2:", "Kx_c2:")
    elif case == "K shape":
        _edit(intri, "K_c2: !!opencv-matrix\n   rows: 3\n   cols: 3", "K_c2: !!opencv-matrix\n   rows: 1\n   cols: 9")
    elif case == "dist count":
        text = intri.read_text()
        start = text.index("dist_c2")
        _edit(intri, text[start : text.index("]", start) + 1], "dist_c2: [ 0.1, 0.2, 0.3 ]")
    elif case == "NaN":
        target = extri
        text = extri.read_text()
        start = text.index("data:", text.index("T_c2"))
        _edit(extri, text[start : text.index("]", start) + 1], "data: [ .nan, 0., 1. ]")
    elif case == "not a number":
        target = extri
        text = extri.read_text()
        start = text.index("data:", text.index("T_c2"))
        _edit(extri, text[start : text.index("]", start) + 1], "data: [ abc, 0., 1. ]")
    elif case == "Rot not orthonormal":
        target = extri
        text = extri.read_text()
        start = text.index("data:", text.index("Rot_c2"))
        _edit(extri, text[start : text.index("]", start) + 1], f"data: [ {_rot_entry(np.asarray(rig[1].R) * 1.01)} ]")
    elif case == "R and Rot disagree":
        target = extri
        text = extri.read_text()
        start = text.index("data:", text.index("Rot_c2"))
        _edit(extri, text[start : text.index("]", start) + 1], f"data: [ {_rot_entry(np.asarray(rig[0].R))} ]")
    elif case == "missing rotation":
        target = extri
        _edit(extri, "R_c2:", "Rx_c2:")
        _edit(extri, "Rot_c2:", "Rotx_c2:")
    elif case == "garbage":
        intri.write_text("names: [ unclosed\n")
    with pytest.raises(CalibrationError) as info:
        read_easymocap(intri, extri)
    message = str(info.value)
    assert str(target) in message and BAD_EASYMOCAP[case] in message, message
    if case != "garbage":
        assert "'c2'" in message, message


# -- Panoptic -------------------------------------------------------------------------------------
def panoptic_entry(cam: Camera, kind: str = "hd") -> dict:
    return {
        "name": cam.name,
        "type": kind,
        "resolution": list(cam.size),
        "K": np.asarray(cam.K).tolist(),
        "distCoef": np.asarray(cam.dist).tolist(),
        "R": np.asarray(cam.R).tolist(),
        "t": (np.asarray(cam.t)[:, None] * 100).tolist(),  # centimetres
    }


def test_panoptic_centimetres_and_type_filter(tmp_path):
    rng = np.random.default_rng(5)
    cams = [random_camera(rng, n) for n in ["00_00", "00_01", "50_01"]]
    entries = [panoptic_entry(cams[0]), panoptic_entry(cams[1]), panoptic_entry(cams[2], "kinect-color")]
    entries[0]["t"] = [[100.0], [-250.0], [12.5]]
    path = tmp_path / "camera_parameters.json"
    path.write_text(json.dumps({"calibDataSource": "test", "cameras": entries}))
    rig = load_calibration(path)
    assert rig.names == ("00_00", "00_01")
    np.testing.assert_array_equal(rig[0].t, [1.0, -2.5, 0.125])
    assert_same_camera(rig[1], cams[1], atol=1e-12)
    assert read_panoptic(path, types=None).names == ("00_00", "00_01", "50_01")
    assert read_panoptic(path, types=["kinect-color"]).names == ("50_01",)


BAD_PANOPTIC = {  # case: (change, expected in the message)
    "missing key": (lambda e: e.pop("K"), "missing key(s) ['K']"),
    "wrong shape": (lambda e: e.__setitem__("R", e["R"][:2]), "R must have shape (3, 3)"),
    "NaN": (lambda e: e["K"][0].__setitem__(2, float("nan")), "K has non-finite"),
    "focal zero": (lambda e: e["K"][1].__setitem__(1, 0.0), "fy=0.0"),
    "not orthonormal": (lambda e: e.__setitem__("R", (np.array(e["R"]) * 1.01).tolist()), "R is not a rotation"),
    "reflection": (lambda e: e.__setitem__("R", (np.array(e["R"]) * [[1], [1], [-1]]).tolist()), "det = -1"),
    "not a number": (lambda e: e["t"][0].__setitem__(0, "12"), "t: '12' is not a number"),
    "resolution": (lambda e: e.__setitem__("resolution", [1920]), "resolution must have shape (2,)"),
}


@pytest.mark.parametrize("case", sorted(BAD_PANOPTIC))
def test_bad_panoptic_names_file_and_camera(tmp_path, case):
    rng = np.random.default_rng(6)
    entries = [panoptic_entry(random_camera(rng, "00_00")), panoptic_entry(random_camera(rng, "00_07"))]
    change, expected = BAD_PANOPTIC[case]
    change(entries[1])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"cameras": entries}))
    with pytest.raises(CalibrationError) as info:
        read_panoptic(path)
    message = str(info.value)
    assert str(path) in message and "'00_07'" in message and expected in message, message


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"cameras": 3}'])
def test_garbage_panoptic_names_file(tmp_path, text):
    path = tmp_path / "garbage.json"
    path.write_text(text)
    with pytest.raises(CalibrationError, match="garbage.json"):
        read_panoptic(path)


# -- Surrey ---------------------------------------------------------------------------------------
def surrey_text(cams: list[tuple[tuple[int, int, int, int], Camera]]) -> str:
    lines = [f"{len(cams)} 1"]
    for (r0, r1, c0, c1), cam in cams:
        K = np.asarray(cam.K).tolist()
        lines += [f"{r0} {r1} {c0} {c1}", f"{K[0][0]!r} {K[1][1]!r} {K[0][2]!r} {K[1][2]!r}", repr(float(cam.dist[0]))]
        lines += [" ".join(repr(float(v)) for v in row) + " " for row in np.asarray(cam.R)]
        lines += [" ".join(repr(float(v)) for v in cam.t)]
    return "\n".join(lines) + "\n"


def surrey_cameras(seed: int) -> list[tuple[tuple[int, int, int, int], Camera]]:
    rng = np.random.default_rng(seed)
    out = []
    for i, bounds in enumerate([(0, 1079, 0, 1919), (10, 489, 20, 659)]):
        cam = random_camera(rng, f"cam{i}")
        cam = Camera(cam.name, cam.size, cam.K, [cam.dist[0], 0, 0, 0, 0], cam.R, cam.t)
        out.append((bounds, cam))
    return out


def test_surrey_reads_sizes_names_and_the_projection_model(tmp_path):
    cams = surrey_cameras(7)
    path = tmp_path / "calibration.txt"
    path.write_text(surrey_text(cams))
    rig = load_calibration(path)
    assert rig.names == ("cam0", "cam1")
    assert rig[0].size == (1920, 1080) and rig[1].size == (640, 480)
    # the README's model: u = fx x'(1 + k1 r^2) + cx with x' = x/z, r^2 = x'^2 + y'^2
    for (_, ref), cam in zip(cams, rig):
        xc_view = np.array([[0.3, -0.2, 2.0], [-1.0, 0.5, 4.0], [0.0, 0.0, 1.0]])
        X = (xc_view - ref.t) @ np.asarray(ref.R)  # points in front of this camera
        xc = X @ np.asarray(ref.R).T + ref.t
        x, y = xc[:, 0] / xc[:, 2], xc[:, 1] / xc[:, 2]
        k = 1 + ref.dist[0] * (x * x + y * y)
        uv = np.stack([ref.K[0, 0] * x * k + ref.K[0, 2], ref.K[1, 1] * y * k + ref.K[1, 2]], axis=1)
        np.testing.assert_allclose(cam.project(X), uv, rtol=0, atol=1e-9)


def test_surrey_accepts_six_digit_rotations(tmp_path):
    cams = surrey_cameras(8)
    text = surrey_text(cams)
    path = tmp_path / "calibration.txt"
    lines = text.splitlines()
    for row in (4, 5, 6):  # camera 0's R rows, printed with 6 significant digits as in the real file
        lines[row] = " ".join(f"{float(v):.6g}" for v in lines[row].split())
    path.write_text("\n".join(lines) + "\n")
    rig = read_surrey(path)
    R = np.asarray(rig[0].R)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R, cams[0][1].R, atol=2e-6)


BAD_SURREY = {  # case: expected in the message
    "not orthonormal": "R is not a rotation",
    "not a number": "line 10: 'x' is not a number",
    "NaN": "line 15: non-finite",
    "focal zero": "fx=0.0",
    "bounds": "line 9: image bounds give a non-positive size",
    "count": "line 11: expected 1 numbers, got 2",
}


@pytest.mark.parametrize("case", sorted(BAD_SURREY))
def test_bad_surrey_names_file_and_camera(tmp_path, case):
    lines = surrey_text(surrey_cameras(9)).splitlines()
    # camera 1 occupies lines 9..15 (1-based), i.e. indices 8..14
    if case == "not orthonormal":
        lines[11] = " ".join(repr(float(v) * 1.01) for v in lines[11].split())
    elif case == "not a number":
        lines[9] = "1000 x 320 240"
    elif case == "NaN":
        lines[14] = "nan 0 1"
    elif case == "focal zero":
        lines[9] = "0 1000 320 240"
    elif case == "bounds":
        lines[8] = "0 479 0 -5"
    elif case == "count":
        lines[10] = "0.1 0.2"
    path = tmp_path / "calibration.txt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CalibrationError) as info:
        read_surrey(path)
    message = str(info.value)
    assert str(path) in message and "'cam1'" in message and BAD_SURREY[case] in message, message


def test_truncated_surrey_names_file(tmp_path):
    path = tmp_path / "calibration.txt"
    path.write_text("\n".join(surrey_text(surrey_cameras(10)).splitlines()[:-3]) + "\n")
    with pytest.raises(CalibrationError, match=r"calibration\.txt.*15 non-empty lines, got 12"):
        read_surrey(path)


# -- detection ------------------------------------------------------------------------------------
def test_detection_by_name_and_content(tmp_path):
    (tmp_path / "a.toml").write_text(ANIPOSE)
    (tmp_path / "anipose.calib").write_text(ANIPOSE)
    (tmp_path / "s.txt").write_text(surrey_text(surrey_cameras(11)))
    (tmp_path / "s.dat").write_text(surrey_text(surrey_cameras(11)))
    rng = np.random.default_rng(12)
    (tmp_path / "p.json").write_text(json.dumps({"cameras": [panoptic_entry(random_camera(rng, "x"))]}))
    assert detect_format(tmp_path / "a.toml") == "anipose"
    assert detect_format(tmp_path / "anipose.calib") == "anipose"
    assert detect_format(tmp_path / "s.txt") == "surrey"
    assert detect_format(str(tmp_path / "s.dat")) == "surrey"
    assert detect_format([tmp_path / "p.json"]) == "panoptic"
    assert detect_format([tmp_path / "i.yml", tmp_path / "e.yml"]) == "easymocap"
    assert load_calibration(tmp_path / "anipose.calib") == load_calibration(tmp_path / "a.toml", fmt="anipose")


@pytest.mark.parametrize(
    "name, text, fmt",
    [
        ("notes.txt", "hello world\n", None),
        ("blob.bin", "\x00\x01 ][ not anything", None),
        ("only.yml", "%YAML:1.0\n", None),
        ("a.toml", ANIPOSE, "bogus"),
        ("missing.toml", None, None),
        ("a.toml", ANIPOSE, "easymocap"),
    ],
)
def test_unknown_or_unreadable_is_an_error_naming_the_file(tmp_path, name, text, fmt):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(CalibrationError, match=name.replace(".", r"\.")):
        load_calibration(path, fmt)
