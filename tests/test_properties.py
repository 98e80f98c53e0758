"""Property-based tests (hypothesis, issue 12): every reader of user files, given a valid file
mangled by random edits (a value replaced by NaN, inf, a string, a list, a table...; a line
deleted, doubled or inserted; the text cut short; characters replaced), either loads or
raises our error type with a message naming the file, never another exception.

Readers: scene.toml, init.json (through load_scene), person files, tracker.toml and every
calibration format. ``max_examples`` is fixed; hypothesis' database (.hypothesis/) is ignored
by git.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from stratapose.errors import StrataposeError  # noqa: E402

SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

VALUES = ["nan", "inf", "-inf", "-1", "0", "1e309", "1e-300", '"x"', '""', "[]", "{}", "true", "[1, 2]",
          "[[1, 2], [3]]", "-0.0", "null", "'", "[nan, nan, nan]", "10000000000000000000000", '"\\u0000"']
EDIT = st.tuples(st.sampled_from(["value", "delete", "dup", "insert", "cut", "char"]), st.integers(0, 10**6),
                 st.sampled_from(VALUES), st.text(max_size=3))
EDITS = st.lists(EDIT, min_size=1, max_size=4)


def mangle(text: str, edits, sep: str = "=") -> str:
    """``text`` with ``edits`` applied in turn (see the module docstring)."""
    for op, k, value, chars in edits:
        lines = text.split("\n")
        i = k % max(len(lines), 1)
        if op == "value":
            with_sep = [j for j, ln in enumerate(lines) if sep in ln]
            if with_sep:
                j = with_sep[k % len(with_sep)]
                head = lines[j].split(sep, 1)[0]
                tail = lines[j].rstrip().endswith(",")
                lines[j] = f"{head}{sep} {value}" + ("," if tail else "")
        elif op == "delete" and lines:
            del lines[i]
        elif op == "dup" and lines:
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, f"k{k % 7} {sep} {value}")
        elif op == "cut":
            text = text[: k % max(len(text), 1)]
            continue
        elif op == "char" and text:
            pos = k % len(text)
            text = text[:pos] + chars + text[pos + 1:]
            continue
        text = "\n".join(lines)
    return text


def loads_or_names(fn, *names: str) -> None:
    """``fn()`` loads, or raises a StrataposeError naming one of ``names`` (another exception
    fails the test)."""
    try:
        fn()
    except StrataposeError as exc:
        msg = str(exc)
        assert any(n in msg for n in names), msg


# ---------------------------------------------------------------------------------------- configs
def test_tracker_toml(tmp_path_factory):
    from stratapose.tracking.config import load_config

    path = tmp_path_factory.mktemp("cfg") / "tracker.toml"
    valid = ('[tracker]\nparticles = 300\ncues = ["overlap", "edge-dt", "colour"]\nresampler = "residual"\n'
             'lost_fitness = 0.2\nocclusion = false\n[weights]\noverlap = 0.5\nedge = 1.0\n[beta]\ntorso = 2.5\n'
             '[dynamics.paper]\ntorso_translation_sd = 0.04\n[cue.colour]\nk_hue = 20.0\n')

    @SETTINGS
    @given(EDITS)
    def check(edits):
        path.write_text(mangle(valid, edits))
        loads_or_names(lambda: load_config(path), str(path))

    check()


def test_person_file(tmp_path_factory):
    from stratapose.body.person import load_person

    path = tmp_path_factory.mktemp("person") / "alice.toml"
    valid = ('format_version = 1\nid = "alice"\nheight = 1.7\n[lengths]\nshin = 0.42\nthigh = 0.43\n'
             '[radii]\nthigh = [0.08, 0.055]\nhead = [0.09, 0.08, 0.11]\n')

    @SETTINGS
    @given(EDITS)
    def check(edits):
        path.write_text(mangle(valid, edits))
        loads_or_names(lambda: load_person(path), str(path))

    check()


# ---------------------------------------------------------------------------------------- scene, init
@pytest.fixture(scope="module")
def scene_folder(tmp_path_factory) -> Path:
    from scene_helpers import build_scene

    return build_scene(tmp_path_factory.mktemp("scene") / "s", frames=range(3))


def test_scene_toml(scene_folder):
    from stratapose.scene.load import load_scene

    path = scene_folder / "scene.toml"
    valid = path.read_text()

    @SETTINGS
    @given(EDITS)
    def check(edits):
        path.write_text(mangle(valid, edits))
        loads_or_names(lambda: load_scene(scene_folder), str(scene_folder))

    try:
        check()
    finally:
        path.write_text(valid)


def test_init_json(scene_folder):
    from stratapose.scene.load import load_scene

    path = scene_folder / "init.json"
    valid = json.dumps(json.loads(path.read_text()), indent=1)

    @SETTINGS
    @given(EDITS)
    def check(edits):
        path.write_text(mangle(valid, edits, sep=":"))
        loads_or_names(lambda: load_scene(scene_folder), str(path))

    try:
        check()
    finally:
        path.write_text(valid)


# ---------------------------------------------------------------------------------------- calibrations
def _rig(n: int = 2):
    from test_calibration import random_camera

    from stratapose.cameras.rig import CameraRig

    rng = np.random.default_rng(1)
    return CameraRig([random_camera(rng, f"c{i}") for i in range(n)])


def _anipose(folder: Path) -> list[Path]:
    from stratapose.cameras.calibration.anipose import write_anipose

    write_anipose(_rig(), folder / "calibration.toml")
    return [folder / "calibration.toml"]


def _easymocap(folder: Path) -> list[Path]:
    from test_calibration import write_easymocap

    return list(write_easymocap(folder, _rig()))


def _panoptic(folder: Path) -> list[Path]:
    from test_calibration import panoptic_entry

    path = folder / "calibration_x.json"
    path.write_text(json.dumps({"calibDataSource": "x", "cameras": [panoptic_entry(c) for c in _rig()]}, indent=1))
    return [path]


def _surrey(folder: Path) -> list[Path]:
    from test_calibration import surrey_cameras, surrey_text

    path = folder / "calibration.txt"
    path.write_text(surrey_text(surrey_cameras(2)))
    return [path]


def _bouguet(folder: Path) -> list[Path]:
    from stratapose.cameras.calibration.bouguet import write_bouguet

    paths = []
    for cam in _rig():
        write_bouguet(cam, folder / f"{cam.name}.cal")
        paths.append(folder / f"{cam.name}.cal")
    return paths


def _qualisys(folder: Path) -> list[Path]:
    from test_calibration_formats import qca_camera, qca_text

    path = folder / "rig.qca.txt"
    path.write_text(qca_text([qca_camera(c) for c in _rig()]))
    return [path]


def _opencv(folder: Path) -> list[Path]:
    from test_calibration_formats import write_opencv_camera

    paths = []
    for cam in _rig():
        path = folder / f"{cam.name}.yml"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        write_opencv_camera(fs, cam, 1.0, True, True)
        fs.release()
        paths.append(path)
    return paths


WRITERS = {"anipose": (_anipose, "="), "easymocap": (_easymocap, ":"), "panoptic": (_panoptic, ":"),
           "surrey": (_surrey, " "), "bouguet": (_bouguet, "="), "qualisys": (_qualisys, "="),
           "opencv": (_opencv, ":")}


@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_calibration_reader(tmp_path_factory, fmt):
    from stratapose.cameras.calibration.load import load_calibration

    folder = tmp_path_factory.mktemp(f"calib-{fmt}")
    write, sep = WRITERS[fmt]
    paths = write(folder)
    originals = [p.read_text() for p in paths]
    load_calibration(paths if len(paths) > 1 else paths[0], fmt, size=(640, 480))  # the valid file loads

    @SETTINGS
    @given(EDITS, st.integers(0, len(paths) - 1))
    def check(edits, which):
        for p, text in zip(paths, originals):
            p.write_text(text)
        paths[which].write_text(mangle(originals[which], edits, sep=sep))
        loads_or_names(lambda: load_calibration(paths if len(paths) > 1 else paths[0], fmt, size=(640, 480)),
                       *(str(p) for p in paths))

    check()
