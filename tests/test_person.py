"""Person files: reading, defaults, errors naming the file and key, writer round trip."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from stratapose.errors import InputError, PersonFileError
from stratapose.body.person import LENGTH_KEYS, RADIUS_KEYS, Person, load_person

EXAMPLE = """\
format_version = 1
id = "alice"
height = 1.72
[lengths]
upper_arm = 0.29
forearm = 0.26
thigh = 0.43
shin = 0.42
shoulder_width = 0.36
hip_width = 0.19
torso = 0.50
neck_head = 0.22
[radii]
upper_arm = [0.05, 0.04]
forearm = [0.04, 0.03]
thigh = [0.08, 0.055]
shin = [0.055, 0.04]
hand = [0.09, 0.045, 0.02]
foot = [0.13, 0.05, 0.04]
head = [0.09, 0.08, 0.11]
torso = [0.17, 0.11]
"""


def _write(tmp_path: Path, text: str, name: str = "alice.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_reads_the_conventions_example(tmp_path):
    p = load_person(_write(tmp_path, EXAMPLE))
    assert p.id == "alice" and p.height == 1.72
    assert p.lengths["upper_arm"] == 0.29 and p.lengths["neck_head"] == 0.22
    assert p.radii["hand"] == (0.09, 0.045, 0.02)
    assert p.radii["torso"] == (0.17, 0.11)
    assert set(p.lengths) == set(LENGTH_KEYS) and set(p.radii) == set(RADIUS_KEYS)


def test_missing_values_come_from_height_drillis_contini(tmp_path):
    p = load_person(_write(tmp_path, 'format_version = 1\nid = "bob"\nheight = 1.80\n[lengths]\nthigh = 0.5\n'))
    assert p.lengths["thigh"] == 0.5
    # Drillis & Contini: shoulder-elbow 0.186 H, elbow-wrist 0.146 H, knee-ankle 0.285-0.039 H,
    # shoulder height 0.818 H - hip 0.530 H for the torso.
    assert math.isclose(p.lengths["upper_arm"], 0.186 * 1.80)
    assert math.isclose(p.lengths["forearm"], 0.146 * 1.80)
    assert math.isclose(p.lengths["shin"], (0.285 - 0.039) * 1.80)
    assert math.isclose(p.lengths["torso"], (0.818 - 0.530) * 1.80)
    assert math.isclose(p.radii["foot"][0], 0.152 / 2 * 1.80)
    for key in RADIUS_KEYS:
        assert all(r > 0 for r in p.radii[key])
    # plausibility of the derived person: arm span roughly height, legs about half of it
    span = p.lengths["shoulder_width"] + 2 * (p.lengths["upper_arm"] + p.lengths["forearm"] + 2 * p.radii["hand"][0])
    assert 0.9 * 1.80 < span < 1.1 * 1.80


def test_from_height_equals_file_with_height_only(tmp_path):
    a = Person.from_height("carol", 1.65)
    b = load_person(_write(tmp_path, 'format_version = 1\nid = "carol"\nheight = 1.65\n', "carol.toml"))
    assert a == b


def test_to_toml_round_trip(tmp_path):
    p = Person.from_height("dave", 1.7712345678901)
    q = load_person(_write(tmp_path, p.to_toml(), "dave.toml"))
    assert q == p
    r = load_person(_write(tmp_path, load_person(_write(tmp_path, EXAMPLE)).to_toml()))
    assert r.radii["head"] == (0.09, 0.08, 0.11)
    assert hash(q) == hash(p)


def test_scaled():
    p = Person.from_height("eve", 1.6)
    s = p.scaled(1.1, 0.9)
    assert math.isclose(s.height, 1.76)
    for k in LENGTH_KEYS:
        assert math.isclose(s.lengths[k], 1.1 * p.lengths[k])
    for k in RADIUS_KEYS:
        np.testing.assert_allclose(s.radii[k], 0.9 * np.asarray(p.radii[k]))
    with pytest.raises(ValueError):
        p.scaled(-1.0)


def test_torso_joints_layout():
    p = Person.from_height("f", 1.7)
    j = p.torso_joints()
    T, sw, hw, nh = (p.lengths[k] for k in ("torso", "shoulder_width", "hip_width", "neck_head"))
    np.testing.assert_allclose(j["pelvis"], [0, -T / 2, 0])
    np.testing.assert_allclose(j["thorax"], [0, T / 2, 0])
    np.testing.assert_allclose(j["l_shoulder"] - j["r_shoulder"], [sw, 0, 0])
    np.testing.assert_allclose((j["l_shoulder"] + j["r_shoulder"]) / 2, j["thorax"])
    np.testing.assert_allclose(j["l_hip"] - j["r_hip"], [hw, 0, 0])
    np.testing.assert_allclose((j["l_hip"] + j["r_hip"]) / 2, j["pelvis"])
    np.testing.assert_allclose(j["head"] - j["thorax"], [0, nh, 0])


@pytest.mark.parametrize(
    "edit, words",
    [
        (("id = \"alice\"", "id = \"alice\"\ncolour = 3"), ["colour", "unknown"]),
        (("thigh = 0.43", "thigh = 0.43\nankle = 0.1"), ["lengths.ankle", "unknown"]),
        (("torso = [0.17, 0.11]", "torso = [0.17, 0.11]\nneck = [0.1, 0.1]"), ["radii.neck", "unknown"]),
        (("thigh = 0.43", 'thigh = "long"'), ["lengths.thigh", "number"]),
        (("thigh = 0.43", "thigh = true"), ["lengths.thigh", "number"]),
        (("thigh = 0.43", "thigh = -0.43"), ["lengths.thigh", "positive"]),
        (("thigh = 0.43", "thigh = nan"), ["lengths.thigh", "positive"]),
        (("hand = [0.09, 0.045, 0.02]", "hand = [0.09, 0.045]"), ["radii.hand", "3 numbers"]),
        (("hand = [0.09, 0.045, 0.02]", 'hand = [0.09, "x", 0.02]'), ["radii.hand[1]", "number"]),
        (("format_version = 1", "format_version = 2"), ["format_version", "1"]),
        (("format_version = 1", 'format_version = "1"'), ["format_version", "1"]),
        (("format_version = 1\n", ""), ["format_version", "missing"]),
        (("height = 1.72", "height = 172"), ["height", "metres"]),
        (("height = 1.72\n", ""), ["height", "missing"]),
        (('id = "alice"', 'id = "al ice"'), ["id"]),
        (("[lengths]", "lengths = 3\n[other]"), ["lengths"]),
    ],
)
def test_errors_name_file_and_key(tmp_path, edit, words):
    old, new = edit
    assert old in EXAMPLE
    path = _write(tmp_path, EXAMPLE.replace(old, new, 1))
    with pytest.raises(PersonFileError) as info:
        load_person(path)
    msg = str(info.value)
    assert str(path) in msg
    for w in words:
        assert w in msg
    assert isinstance(info.value, InputError)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(PersonFileError, match="nobody.toml"):
        load_person(tmp_path / "nobody.toml")
    path = _write(tmp_path, "format_version = = 1\n", "broken.toml")
    with pytest.raises(PersonFileError, match="broken.toml.*TOML"):
        load_person(path)
