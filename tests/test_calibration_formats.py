"""The bouguet, qualisys and opencv readers and size-less easymocap files, on synthetic files.

Each reader's cameras are checked against cv2.projectPoints with the parameters the file
was written from (an independent projection), and every error names the file, the camera
and the key.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from stratapose.cameras.calibration.bouguet import read_bouguet, write_bouguet
from stratapose.cameras.calibration.easymocap import read_easymocap
from stratapose.cameras.calibration.load import detect_format, load_calibration
from stratapose.cameras.calibration.opencv import read_opencv
from stratapose.cameras.calibration.qualisys import read_qualisys
from stratapose.cameras.camera import Camera
from stratapose.errors import CalibrationError


def studio_camera(rng: np.random.Generator, name: str, size=(640, 480)) -> Camera:
    """A camera 3-5 m from the origin looking at it, with mild distortion."""
    w, h = size
    f = rng.uniform(500, 1500)
    K = np.array([[f, 0, w / 2 + rng.normal(0, 5)], [0, f * rng.uniform(0.99, 1.01), h / 2 + rng.normal(0, 5)],
                  [0, 0, 1]])
    dist = rng.normal(size=5) * [0.1, 0.05, 1e-3, 1e-3, 0.01]
    centre = rng.normal(size=3)
    centre *= rng.uniform(3, 5) / np.linalg.norm(centre)
    z = -centre / np.linalg.norm(centre)
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return Camera(name, size, K, dist, R, -R @ centre)


def points_in_front(rng: np.random.Generator, n: int = 200) -> np.ndarray:
    return rng.uniform(-0.8, 0.8, size=(n, 3))


def assert_projects_like_opencv(cam: Camera, K, dist, R, t, X: np.ndarray, atol: float = 1e-6) -> None:
    """``cam`` projects ``X`` as cv2.projectPoints with the given parameters."""
    ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cv2.Rodrigues(np.asarray(R, float))[0], np.asarray(t, float),
                               np.asarray(K, float), np.asarray(dist, float))
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), rtol=0, atol=atol)


# -- bouguet --------------------------------------------------------------------------------------
def bouguet_text(cam: Camera, rvec=None) -> str:
    K = cam.K
    rvec = cv2.Rodrigues(np.asarray(cam.R))[0].reshape(3) if rvec is None else rvec
    values = [K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0, *cam.dist, *cam.R.reshape(-1), *(cam.t * 1000), *rvec]
    return "".join(f"{v:.12f}\n" for v in values)


def test_bouguet_files_read_as_opencv_projects(tmp_path):
    rng = np.random.default_rng(1)
    cams = [studio_camera(rng, f"Camera{i}") for i in (1, 2, 3)]
    paths = []
    for cam in cams:
        paths.append(tmp_path / f"{cam.name}.cal")
        paths[-1].write_text(bouguet_text(cam))
    assert detect_format(paths) == "bouguet" and detect_format(paths[0]) == "bouguet"
    rig = load_calibration(paths, size=(640, 480))
    assert rig.names == ("Camera1", "Camera2", "Camera3") and all(c.size == (640, 480) for c in rig)
    X = points_in_front(rng)
    for got, cam in zip(rig, cams):
        assert_projects_like_opencv(got, cam.K, cam.dist, cam.R, cam.t, X, atol=1e-5)
        np.testing.assert_allclose(got.centre, cam.centre, atol=1e-9)
    # a size per camera (as a scene's images give it)
    sizes = {"Camera1": (640, 480), "Camera2": (800, 600), "Camera3": (320, 240)}
    assert [c.size for c in load_calibration(paths, size=sizes.get)] == list(sizes.values())


def test_write_bouguet_reads_back(tmp_path):
    cam = studio_camera(np.random.default_rng(2), "side")
    write_bouguet(cam, tmp_path / "side.cal")
    back = read_bouguet(tmp_path / "side.cal", size=cam.size)[0]
    assert back.name == "side" and back.size == cam.size
    for key in ("K", "dist", "R", "t"):
        np.testing.assert_allclose(getattr(back, key), getattr(cam, key), rtol=0, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("edit, message", [
    (lambda lines: lines[:-1], r"expected 25 numbers .*got 24"),
    (lambda lines: lines[:3] + ["abc"] + lines[4:], r"line 4: 'abc' is not a number"),
    (lambda lines: lines[:4] + ["0.5"] + lines[5:], r"skew \(line 5\) must be 0"),
    (lambda lines: lines[:22] + ["0.3", "0.2", "0.1"], r"rvec \(lines 23-25\) and R \(lines 11-19\) disagree"),
    (lambda lines: lines[:10] + ["2"] + lines[11:], r"R \(lines 11-19\) is not a rotation"),
])
def test_bouguet_errors_name_file_camera_and_key(tmp_path, edit, message):
    cam = studio_camera(np.random.default_rng(3), "Camera1")
    path = tmp_path / "Camera1.cal"
    path.write_text("\n".join(edit(bouguet_text(cam).splitlines())) + "\n")
    with pytest.raises(CalibrationError, match=r"Camera1\.cal: camera 'Camera1': " + message):
        load_calibration(path, size=(640, 480))


def test_bouguet_without_a_size_is_an_error(tmp_path):
    path = tmp_path / "Camera7.cal"
    path.write_text(bouguet_text(studio_camera(np.random.default_rng(4), "Camera7")))
    with pytest.raises(CalibrationError, match=r"Camera7\.cal: camera 'Camera7': the image size is unknown.*--size"):
        load_calibration(path)
    with pytest.raises(CalibrationError, match=r"camera 'Camera7': the image size is unknown"):
        load_calibration(path, size={"other": (640, 480)})


# -- opencv ---------------------------------------------------------------------------------------
def write_opencv_camera(fs: cv2.FileStorage, cam: Camera, units: float, rvec: bool, size: bool) -> None:
    fs.write("camera_matrix", np.asarray(cam.K))
    fs.write("distortion_coefficients", np.asarray(cam.dist).reshape(1, 5))
    if rvec:
        fs.write("rvec", cv2.Rodrigues(np.asarray(cam.R))[0])
    else:
        fs.write("R", np.asarray(cam.R))
    fs.write("tvec" if rvec else "T", (np.asarray(cam.t) / units).reshape(3, 1))
    if size:
        fs.write("image_width", cam.size[0])
        fs.write("image_height", cam.size[1])


@pytest.mark.parametrize("suffix", [".yml", ".xml"])
def test_opencv_one_file_per_camera(tmp_path, suffix):
    rng = np.random.default_rng(5)
    cams = [studio_camera(rng, "left", (1280, 720)), studio_camera(rng, "right", (1280, 720))]
    paths = []
    for i, cam in enumerate(cams):
        paths.append(tmp_path / f"{cam.name}{suffix}")
        fs = cv2.FileStorage(str(paths[-1]), cv2.FILE_STORAGE_WRITE)
        write_opencv_camera(fs, cam, 0.001, rvec=bool(i), size=True)
        fs.release()
    assert detect_format(paths) == "opencv"
    rig = load_calibration(paths, units="mm")
    assert rig.names == ("left", "right") and all(c.size == (1280, 720) for c in rig)
    X = points_in_front(rng)
    for got, cam in zip(rig, cams):
        assert_projects_like_opencv(got, cam.K, cam.dist, cam.R, cam.t, X)
    # T read as metres by default: the cameras are 1000 times further away
    far = load_calibration(paths)
    np.testing.assert_allclose(far[0].t, cams[0].t * 1000, rtol=1e-12)


def test_opencv_one_file_for_all_cameras(tmp_path):
    rng = np.random.default_rng(6)
    cams = [studio_camera(rng, n) for n in ("c0", "c1", "c2")]
    path = tmp_path / "rig.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.startWriteStruct("cameras", cv2.FileNode_MAP)
    for i, cam in enumerate(cams):
        fs.startWriteStruct(cam.name, cv2.FileNode_MAP)
        write_opencv_camera(fs, cam, 0.01, rvec=i == 1, size=i != 2)
        fs.endWriteStruct()
    fs.endWriteStruct()
    fs.release()
    assert detect_format(path) == "opencv"
    with pytest.raises(CalibrationError, match=r"rig\.yaml: camera 'c2': the image size is unknown"):
        load_calibration(path, units="cm")
    rig = read_opencv(path, size=(640, 480), units="cm")
    assert rig.names == ("c0", "c1", "c2")
    X = points_in_front(rng)
    for got, cam in zip(rig, cams):
        assert got.size == cam.size
        assert_projects_like_opencv(got, cam.K, cam.dist, cam.R, cam.t, X)


def test_opencv_errors_name_file_camera_and_key(tmp_path):
    cam = studio_camera(np.random.default_rng(7), "cam")
    path = tmp_path / "cam.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.asarray(cam.K))
    fs.write("distortion_coefficients", np.asarray(cam.dist))
    fs.write("T", np.asarray(cam.t))
    fs.release()
    with pytest.raises(CalibrationError, match=r"cam\.yml: camera 'cam': missing key 'R' \(3x3\) or 'rvec'"):
        load_calibration(path, size=(640, 480))
    with pytest.raises(CalibrationError, match=r"cam\.yml.*units must be one of m, cm, mm, got 'in'"):
        load_calibration(path, units="in")
    with pytest.raises(CalibrationError, match=r"a\.toml.*the anipose format fixes its units"):
        (tmp_path / "a.toml").write_text("")
        load_calibration(tmp_path / "a.toml", units="mm")


# -- qualisys -------------------------------------------------------------------------------------
def qca_camera(cam: Camera, left: int = 0, top: int = 0, model: str = "Miqus Video", extra: str = "") -> str:
    """A Qualisys <camera> element for ``cam`` (the inverse of the documented reading)."""
    M = np.diag([1.0, -1.0, -1.0]) @ cam.R  # rows: the camera's axes, Qualisys' frame (y up, -z forward)
    C = cam.centre * 1000
    K, d = cam.K, cam.dist * 64
    w, h = cam.size
    r = " ".join(f'r{i + 1}{j + 1}="{float(M[i, j])!r}"' for i in range(3) for j in range(3))
    return (
        f'<camera active="1" model="{model}" serial="{cam.name}" viewrotation="0"{extra}>'
        f'<fov_video left="{left}" top="{top}" right="{left + w - 1}" bottom="{top + h - 1}"/>'
        f'<transform {r} x="{float(C[0])!r}" y="{float(C[1])!r}" z="{float(C[2])!r}"/>'
        f'<intrinsic focalLengthU="{float(K[0, 0] * 64)!r}" focalLengthV="{float(K[1, 1] * 64)!r}" '
        f'centerPointU="{float((K[0, 2] + left) * 64)!r}" centerPointV="{float((K[1, 2] + top) * 64)!r}" '
        f'radialDistortion1="{float(d[0])!r}" radialDistortion2="{float(d[1])!r}" radialDistortion3="{float(d[4])!r}" '
        f'tangentalDistortion1="{float(d[2])!r}" tangentalDistortion2="{float(d[3])!r}" skew="0"/></camera>'
    )


def qca_text(cameras: list[str]) -> str:
    return ("<?xml version='1.0' encoding='ASCII'?>\n<calibration type=\"regular\"><cameras>"
            + "".join(cameras) + "</cameras></calibration>\n")


def test_qualisys_reads_as_opencv_projects(tmp_path):
    rng = np.random.default_rng(8)
    cams = [studio_camera(rng, "cam_01", (1088, 1920)), studio_camera(rng, "cam_02", (1920, 1088))]
    marker = studio_camera(rng, "marker", (1024, 1024))
    path = tmp_path / "Calib.qca.txt"
    path.write_text(qca_text([qca_camera(cams[0]), qca_camera(marker, model="Arqus A12"),
                              qca_camera(cams[1], left=16, top=8)]))
    assert detect_format(path) == "qualisys"
    rig = read_qualisys(path)
    assert rig.names == ("cam_01", "cam_02")  # video cameras only
    X = points_in_front(rng)
    for got, cam in zip(rig, cams):
        assert got.size == cam.size
        assert_projects_like_opencv(got, cam.K, cam.dist, cam.R, cam.t, X)
    # content decides for other names, and a Qualisys file is not called a Surrey one
    other = tmp_path / "calib.txt"
    other.write_text(path.read_text())
    assert detect_format(other) == "qualisys"


def test_qualisys_video_resolution_scales(tmp_path):
    cam = studio_camera(np.random.default_rng(9), "v", (1920, 1080))
    path = tmp_path / "c.qca.txt"
    path.write_text(qca_text([qca_camera(cam, extra=' video_resolution="720p"')]))
    got = read_qualisys(path)[0]
    assert got.size == (1280, 720)
    np.testing.assert_allclose(got.K[:2], cam.K[:2] * 720 / 1080, rtol=1e-12)


def test_qualisys_errors(tmp_path):
    cam = studio_camera(np.random.default_rng(10), "cam_09")
    path = tmp_path / "c.qca.txt"
    path.write_text(qca_text([qca_camera(cam).replace('viewrotation="0"', 'viewrotation="90"')]))
    with pytest.raises(CalibrationError, match=r"c\.qca\.txt: camera 'cam_09': viewrotation='90'"):
        read_qualisys(path)
    path.write_text(qca_text([re.sub(r' focalLengthV="[^"]*"', "", qca_camera(cam))]))
    with pytest.raises(CalibrationError, match=r"c\.qca\.txt: camera 'cam_09': <intrinsic> lacks the attribute 'focalLengthV'"):
        load_calibration(path)
    path.write_text("<calibration><cameras><camera")
    with pytest.raises(CalibrationError, match=r"c\.qca\.txt: not valid XML"):
        load_calibration(path)


# -- easymocap without a size ---------------------------------------------------------------------
def test_easymocap_without_image_size_takes_the_given_one(tmp_path):
    rng = np.random.default_rng(11)
    cams = [studio_camera(rng, "1"), studio_camera(rng, "2")]
    intri, extri = tmp_path / "intri.yml", tmp_path / "extri.yml"
    fi = cv2.FileStorage(str(intri), cv2.FILE_STORAGE_WRITE)
    fe = cv2.FileStorage(str(extri), cv2.FILE_STORAGE_WRITE)
    fi.write("names", ["1", "2"])
    fe.write("names", ["1", "2"])
    for cam in cams:
        fi.write(f"K_{cam.name}", np.asarray(cam.K))
        fi.write(f"dist_{cam.name}", np.asarray(cam.dist).reshape(1, 5))
        fe.write(f"R_{cam.name}", cv2.Rodrigues(np.asarray(cam.R))[0])
        fe.write(f"T_{cam.name}", np.asarray(cam.t).reshape(3, 1))
    fi.release()
    fe.release()
    with pytest.raises(CalibrationError, match=r"intri\.yml: camera '1': missing key 'W_1'.*--size"):
        read_easymocap(intri, extri)
    rig = load_calibration([intri, extri], size={"1": (640, 480), "2": (800, 600)})
    assert [c.size for c in rig] == [(640, 480), (800, 600)]
    X = points_in_front(rng)
    for got, cam in zip(rig, cams):
        assert_projects_like_opencv(got, cam.K, cam.dist, cam.R, cam.t, X)
    with pytest.raises(CalibrationError, match=r"intri\.yml: camera '2': the image size is unknown"):
        load_calibration([intri, extri], size={"1": (640, 480)})


# -- scenes ---------------------------------------------------------------------------------------
def test_scene_with_cal_files_takes_sizes_from_its_images(tmp_path):
    from stratapose.scene.load import _rig

    rng = np.random.default_rng(12)
    names = ["Camera1", "Camera2"]
    for name, size in zip(names, [(640, 480), (320, 240)]):
        (tmp_path / f"{name}.cal").write_text(bouguet_text(studio_camera(rng, name, size)))
        (tmp_path / "images" / name).mkdir(parents=True)
        cv2.imwrite(str(tmp_path / "images" / name / "000000.png"), np.zeros((size[1], size[0]), np.uint8))
    problems: list[str] = []
    cfg = {"calibration": [f"{n}.cal" for n in names], "calibration_format": "bouguet"}
    rig, names_found = _rig(cfg, tmp_path, "scene.toml", problems)
    assert problems == [] and [c.size for c in rig] == [(640, 480), (320, 240)] and names_found == names
    problems = []
    assert _rig({**cfg, "calibration_units": "ft"}, tmp_path, "scene.toml", problems)[0] is not None
    assert problems == ["scene.toml: calibration_units: expected one of m | cm | mm, got 'ft'"]
    for f in (tmp_path / "images" / "Camera2").iterdir():
        f.unlink()
    problems = []
    assert _rig(cfg, tmp_path, "scene.toml", problems)[0] is None
    assert len(problems) == 1 and "Camera2.cal: camera 'Camera2': the image size is unknown" in problems[0]
