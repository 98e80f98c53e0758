"""The person model: bone lengths and shape radii, read from ``people/<id>.toml``.

File format (conventions, "Person file")::

    format_version = 1
    id = "alice"
    height = 1.72
    [lengths]   # metres, joint to joint; any missing one is derived from height
    upper_arm = 0.29 ...
    [radii]     # metres; optional, any missing one is derived from height
    upper_arm = [0.05, 0.04] ...

Unknown keys, wrong types, non-finite or non-positive numbers and any ``format_version``
other than 1 are :class:`~stratapose.errors.PersonFileError` naming the file and the key.

Anthropometric defaults
-----------------------
Every missing value is ``ratio * height``. Segment-length ratios are those of Drillis &
Contini (1966, "Body segment parameters", Tech. Rep. 1166-03, New York University), as
reproduced in D. A. Winter, *Biomechanics and Motor Control of Human Movement* (4th ed.
2009, Fig. 4.1). Heights of landmarks above the floor in that figure: shoulder 0.818 H,
chin 0.870 H, hip (greater trochanter) 0.530 H, knee 0.285 H, ankle 0.039 H. Widths that
the figure gives across the outer body (shoulder breadth 0.259 H, hip breadth 0.191 H) are
turned into joint-centre distances by moving each joint one limb radius inwards. Radii
with no tabulated source were chosen so that a 1.72 m person gets the example person of
the conventions; they are marked "example".

========================  ==========================  ========================================
key                       ratio of height             source
========================  ==========================  ========================================
lengths.upper_arm         0.186                       D&C shoulder-elbow
lengths.forearm           0.146                       D&C elbow-wrist
lengths.thigh             0.245                       D&C hip 0.530 - knee 0.285
lengths.shin              0.246                       D&C knee 0.285 - ankle 0.039
lengths.torso             0.288                       D&C shoulder 0.818 - hip 0.530
lengths.neck_head         0.117                       D&C head centre (0.870+1)/2 - shoulder 0.818
lengths.shoulder_width    0.201                       D&C breadth 0.259 - 2 x radii.upper_arm[0]
lengths.hip_width         0.098                       D&C breadth 0.191 - 2 x radii.thigh[0]
radii.upper_arm           (0.029, 0.023)              example
radii.forearm             (0.023, 0.0175)             example
radii.thigh               (0.0465, 0.032)             example
radii.shin                (0.032, 0.023)              example
radii.hand                (0.054, 0.026, 0.0116)      D&C hand length 0.108 / 2; example
radii.foot                (0.076, 0.0275, 0.0233)     D&C foot length 0.152 / 2, breadth 0.055 / 2; example
radii.head                (0.052, 0.0465, 0.065)      example; D&C head height 0.130 / 2
radii.torso               (0.0955, 0.064)             D&C hip breadth 0.191 / 2; example
========================  ==========================  ========================================

Torso-frame joints (fixed; origin = torso centre, +y up the spine, +x to the person's left,
+z forward): pelvis ``(0, -torso/2, 0)``, thorax ``(0, +torso/2, 0)``, shoulders at thorax
``+-shoulder_width/2`` along x (l_ at +x), hips at pelvis ``+-hip_width/2`` along x, head at
thorax ``+ neck_head`` along +y.
"""

from __future__ import annotations

import logging
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import PersonFileError

_log = logging.getLogger(__name__)
from stratapose.body.layout import JOINTS, LIMBS

__all__ = [
    "FORMAT_VERSION",
    "LENGTH_KEYS",
    "RADIUS_KEYS",
    "LENGTH_RATIOS",
    "RADIUS_RATIOS",
    "Person",
    "load_person",
]

FORMAT_VERSION = 1
ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]+$")

LENGTH_RATIOS: dict[str, float] = {
    "upper_arm": 0.186,
    "forearm": 0.146,
    "thigh": 0.245,
    "shin": 0.246,
    "shoulder_width": 0.201,
    "hip_width": 0.098,
    "torso": 0.288,
    "neck_head": 0.117,
}
RADIUS_RATIOS: dict[str, tuple[float, ...]] = {
    "upper_arm": (0.029, 0.023),
    "forearm": (0.023, 0.0175),
    "thigh": (0.0465, 0.032),
    "shin": (0.032, 0.023),
    "hand": (0.054, 0.026, 0.0116),
    "foot": (0.076, 0.0275, 0.0233),
    "head": (0.052, 0.0465, 0.065),
    "torso": (0.0955, 0.064),
}
LENGTH_KEYS: tuple[str, ...] = tuple(LENGTH_RATIOS)
RADIUS_KEYS: tuple[str, ...] = tuple(RADIUS_RATIOS)
TOP_KEYS: tuple[str, ...] = ("format_version", "id", "height", "lengths", "radii")
MAX_HEIGHT = 3.0


def _number(value: Any, where: str, key: str) -> float:
    """A positive finite float, else PersonFileError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PersonFileError(f"{where}: {key} must be a number (metres), got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise PersonFileError(f"{where}: {key} must be a positive finite number (metres), got {value!r}")
    return v


@dataclass(frozen=True)
class Person:
    """A person's body model dimensions (metres).

    Attributes
    ----------
    id : matches ``^[A-Za-z0-9_-]+$``.
    height : standing height; the source of every default.
    lengths : all of ``LENGTH_KEYS`` -> float.
    radii : all of ``RADIUS_KEYS`` -> tuple of 2 (cones: proximal, distal) or 3 (ellipsoids).
    """

    id: str
    height: float
    lengths: dict[str, float] = field(default_factory=dict)
    radii: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        data = {"format_version": FORMAT_VERSION, "id": self.id, "height": self.height,
                "lengths": dict(self.lengths), "radii": {k: list(v) for k, v in self.radii.items()}}
        checked = _parse(data, f"Person({self.id!r})")
        object.__setattr__(self, "height", checked["height"])
        object.__setattr__(self, "lengths", checked["lengths"])
        object.__setattr__(self, "radii", checked["radii"])

    def __hash__(self) -> int:
        return hash(self.to_toml())

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_height(cls, id: str, height: float) -> Person:
        """All lengths and radii from ``height`` with the ratios of the module table."""
        return cls(id=id, height=height)

    @classmethod
    def load(cls, path: str | Path) -> Person:
        """Read ``people/<id>.toml``; every problem is a PersonFileError naming ``path``."""
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise PersonFileError(f"{path}: person file not found") from None
        except OSError as exc:
            raise PersonFileError(f"{path}: cannot read person file: {exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise PersonFileError(f"{path}: not valid TOML: {exc}") from None
        checked = _parse(data, str(path))
        return cls(id=checked["id"], height=checked["height"], lengths=checked["lengths"], radii=checked["radii"])

    def to_toml(self) -> str:
        """The person file text (every length and radius written; reads back equal)."""
        lines = [f"format_version = {FORMAT_VERSION}", f'id = "{self.id}"', f"height = {self.height!r}", "", "[lengths]"]
        lines += [f"{k} = {self.lengths[k]!r}" for k in LENGTH_KEYS]
        lines += ["", "[radii]"]
        lines += [f"{k} = [{', '.join(repr(float(x)) for x in self.radii[k])}]" for k in RADIUS_KEYS]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.to_toml(), encoding="utf-8")
        return path

    def scaled(self, length_factor: float, radius_factor: float = 1.0, id: str | None = None) -> Person:
        """A copy with every length (and height) times ``length_factor`` and every radius times
        ``radius_factor`` (mismatched-model experiments)."""
        lf = float(length_factor)
        rf = float(radius_factor)
        if not (math.isfinite(lf) and lf > 0 and math.isfinite(rf) and rf > 0):
            raise ValueError(f"scale factors must be positive and finite, got {length_factor!r}, {radius_factor!r}")
        return Person(
            id=self.id if id is None else id,
            height=self.height * lf,
            lengths={k: v * lf for k, v in self.lengths.items()},
            radii={k: tuple(x * rf for x in v) for k, v in self.radii.items()},
        )

    # -- derived geometry ----------------------------------------------------------------
    def torso_joints(self) -> dict[str, np.ndarray]:
        """Joints fixed in the torso frame: name -> (3,) for pelvis, thorax, head, shoulders, hips."""
        half = 0.5 * self.lengths["torso"]
        sw = 0.5 * self.lengths["shoulder_width"]
        hw = 0.5 * self.lengths["hip_width"]
        return {
            "pelvis": np.array([0.0, -half, 0.0]),
            "thorax": np.array([0.0, half, 0.0]),
            "head": np.array([0.0, half + self.lengths["neck_head"], 0.0]),
            "l_shoulder": np.array([sw, half, 0.0]),
            "r_shoulder": np.array([-sw, half, 0.0]),
            "l_hip": np.array([hw, -half, 0.0]),
            "r_hip": np.array([-hw, -half, 0.0]),
        }

    def torso_joint_array(self) -> np.ndarray:
        """(15, 3): the torso-frame joints at their JOINTS index, NaN for elbows/wrists/knees/ankles."""
        out = np.full((len(JOINTS), 3), np.nan)
        for name, p in self.torso_joints().items():
            out[JOINTS.index(name)] = p
        return out

    def limb_lengths(self, k: int) -> tuple[float, float]:
        """(upper, lower) bone length of limb ``k`` (0..3 = l_arm, r_arm, l_leg, r_leg)."""
        limb = LIMBS[k]
        return self.lengths[limb.upper_key], self.lengths[limb.lower_key]


def load_person(path: str | Path) -> Person:
    """Read a person file (see :meth:`Person.load`)."""
    return Person.load(path)


def _parse(data: dict[str, Any], where: str) -> dict[str, Any]:
    """Validate a person table and fill defaults; returns id, height, lengths, radii."""
    if not isinstance(data, dict):
        raise PersonFileError(f"{where}: expected a table, got {type(data).__name__}")
    for key in data:
        if key not in TOP_KEYS:
            raise PersonFileError(f"{where}: unknown key {key!r} (expected one of {', '.join(TOP_KEYS)})")
    if "format_version" not in data:
        raise PersonFileError(f"{where}: format_version is missing (expected format_version = {FORMAT_VERSION})")
    version = data["format_version"]
    if isinstance(version, bool) or not isinstance(version, int) or version != FORMAT_VERSION:
        raise PersonFileError(f"{where}: format_version must be {FORMAT_VERSION}, got {version!r}")
    pid = data.get("id")
    if not isinstance(pid, str) or not ID_PATTERN.match(pid):
        raise PersonFileError(f"{where}: id must be a string matching ^[A-Za-z0-9_-]+$, got {pid!r}")
    if "height" not in data:
        raise PersonFileError(f"{where}: height is missing (metres; it fills any missing length or radius)")
    height = _number(data["height"], where, "height")
    if height > MAX_HEIGHT:
        raise PersonFileError(f"{where}: height must be in metres (at most {MAX_HEIGHT}), got {height!r}")

    lengths_in = data.get("lengths", {})
    if not isinstance(lengths_in, dict):
        raise PersonFileError(f"{where}: [lengths] must be a table, got {type(lengths_in).__name__}")
    lengths: dict[str, float] = {}
    for key in lengths_in:
        if key not in LENGTH_RATIOS:
            raise PersonFileError(f"{where}: unknown key lengths.{key} (expected one of {', '.join(LENGTH_KEYS)})")
    for key, ratio in LENGTH_RATIOS.items():
        if key in lengths_in:
            lengths[key] = _number(lengths_in[key], where, f"lengths.{key}")
        else:
            lengths[key] = ratio * height
    for key in LENGTH_RATIOS:
        if key in lengths_in and lengths[key] > height:
            _log.warning("%s: lengths.%s = %g m is longer than the person's height (%g m): a typing error or "
                         "centimetres?", where, key, lengths[key], height)

    radii_in = data.get("radii", {})
    if not isinstance(radii_in, dict):
        raise PersonFileError(f"{where}: [radii] must be a table, got {type(radii_in).__name__}")
    radii: dict[str, tuple[float, ...]] = {}
    for key in radii_in:
        if key not in RADIUS_RATIOS:
            raise PersonFileError(f"{where}: unknown key radii.{key} (expected one of {', '.join(RADIUS_KEYS)})")
    for key, ratios in RADIUS_RATIOS.items():
        if key in radii_in:
            value = radii_in[key]
            if not isinstance(value, (list, tuple)) or len(value) != len(ratios):
                raise PersonFileError(
                    f"{where}: radii.{key} must be a list of {len(ratios)} numbers (metres), got {value!r}"
                )
            radii[key] = tuple(_number(x, where, f"radii.{key}[{i}]") for i, x in enumerate(value))
        else:
            radii[key] = tuple(r * height for r in ratios)
    return {"id": pid, "height": height, "lengths": lengths, "radii": radii}
