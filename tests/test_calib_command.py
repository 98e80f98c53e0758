"""`stratapose calib show` and `stratapose calib convert`, end to end through the CLI."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from stratapose.cameras.calibration.bouguet import write_bouguet
from stratapose.cameras.calibration.load import load_calibration
from stratapose.cameras.camera import Camera
from stratapose.cameras.survey import PLAN_SIZE, detect_up
from stratapose.cli import main


def ring(n: int = 4, up: int = 2) -> list[Camera]:
    """``n`` cameras on a 3 m circle, 2.5 m up along world axis ``up``, looking at the point 1 m up."""
    e = np.eye(3)
    a, b, u = e[(up + 1) % 3], e[(up + 2) % 3], e[up]
    cams = []
    for i in range(n):
        ang = 2 * np.pi * i / n + 0.4  # (not at a half turn: cv2.Rodrigues loses digits there)
        c = 3 * (np.cos(ang) * a + np.sin(ang) * b) + 2.5 * u
        z = (1.0 * u - c) / np.linalg.norm(1.0 * u - c)
        x = np.cross(z, u)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z])
        K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
        cams.append(Camera(f"Camera{i + 1}", (640, 480), K, [-0.3, 0.1, 0, 0, 0], R, -R @ c))
    return cams


@pytest.fixture
def cal_files(tmp_path):
    paths = []
    for cam in ring():
        paths.append(tmp_path / f"{cam.name}.cal")
        write_bouguet(cam, paths[-1])
    return [str(p) for p in paths]


def test_show_prints_cameras_and_writes_the_plan(tmp_path, cal_files, capsys):
    plan = tmp_path / "plan.png"
    assert main(["calib", "show", *cal_files, "--size", "640x480", "-o", str(plan)]) == 0
    out = capsys.readouterr().out
    assert "4 cameras" in out and "up +z (detected" in out
    for i in range(1, 5):
        assert f"Camera{i}: 640x480 px, f 600.00 600.00, c 320.00 240.00" in out
    assert out.count("3.000 m from the rig centre") == 4
    # the mean of the three others is 1 m from the centre on the far side: 4 m away
    assert out.count("4.000 m from the others' mean") == 4
    assert out.count("deg below horizontal") == 4
    img = cv2.imread(str(plan))
    assert img is not None and (img.shape[1], img.shape[0]) == PLAN_SIZE
    assert f"wrote {plan} ({PLAN_SIZE[0]}x{PLAN_SIZE[1]}" in out


@pytest.mark.parametrize("up", [0, 1, 2])
def test_up_is_detected_from_the_cameras(up):
    from stratapose.cameras.rig import CameraRig

    assert detect_up(CameraRig(ring(up=up)))[0] == "+" + "xyz"[up]


def test_convert_writes_anipose_equal_to_the_source(tmp_path, cal_files, capsys):
    out = tmp_path / "rig.toml"
    assert main(["calib", "convert", *cal_files, "--size", "640x480", "-o", str(out)]) == 0
    assert f"wrote {out} (anipose TOML, 4 cameras" in capsys.readouterr().out
    src, back = load_calibration(cal_files, size=(640, 480)), load_calibration(out)
    assert back.names == src.names
    for a, b in zip(src, back):
        assert a.size == b.size
        for key in ("K", "dist", "R", "t"):
            np.testing.assert_allclose(getattr(b, key), getattr(a, key), rtol=0, atol=1e-9, err_msg=key)


@pytest.mark.parametrize("argv, message", [
    (["show", "{cal}"], r"Camera1\.cal: camera 'Camera1': the image size is unknown"),
    (["show", "{cal}", "--size", "640by480"], r"--size '640by480': expected WxH"),
    (["show", "{missing}"], r"nothing\.toml: calibration file not found"),
    (["convert", "{cal}", "--size", "640x480", "-o", "{tmp}/out.json"], r"-o .*out\.json: anipose calibrations are \.toml"),
    (["show", "{cal}", "--size", "640x480", "-o", "{tmp}/plan.jpg"], r"the plan is written as \.png"),
    (["show", "{cal}", "--size", "640x480", "--units", "mm"], r"the bouguet format fixes its units"),
])
def test_bad_input_exits_2_naming_the_file_and_key(tmp_path, cal_files, capsys, argv, message):
    subst = {"cal": cal_files[0], "missing": str(tmp_path / "nothing.toml"), "tmp": str(tmp_path)}
    assert main(["calib", *[a.format(**subst) for a in argv]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stratapose calib: error: ")
    import re

    assert re.search(message, err), err


def test_calib_without_action_exits_2(capsys):
    assert main(["calib"]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["calib", "show"])
    assert exc.value.code == 2
