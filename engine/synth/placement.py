"""Where the people of a BVH take stand: the layouts of ``stratapose synth --placement``.

A BVH take is placed by one rigid motion per person, a turn about the vertical through
the centre of its pelvis path and a horizontal shift (z up, floor at 0, after
``retarget.place`` has put the lowest ankle at the ankle height):

``joints' = Rz(phi) joints + t``

with ``t`` horizontal, chosen so that the bounding box of the turned pelvis path (in the
floor plane) is centred on the person's slot ``(x, y)``. ``phi`` turns the take's *reference direction* onto the slot's heading:
the direction of travel (first to last pelvis position) when the pelvis travels at least
``MIN_TRAVEL`` m, else the median facing direction ``(l_hip - r_hip) x up``.

Layouts (``parse_placement``):

- ``ring`` or ``ring:R``: person ``p`` of ``P`` at angle ``2 pi p / P`` (from +x,
  counter-clockwise) on a circle of radius ``R`` (default ``RING_RADIUS`` = 1 m) about
  the origin; a travelling take walks counter-clockwise along the circle's tangent
  (heading = slot angle + 90 degrees), a take in place faces the centre (slot angle +
  180 degrees). Rotated copies of one take stay ``2 |x| sin(pi / P)`` apart at every
  frame, ``|x|`` the pelvis's distance from the origin.
- ``X:Y:DEG,X:Y:DEG,...``: one slot per person, its centre in metres and the heading of
  its reference direction in degrees from +x (``X:Y`` alone: the take is not turned).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratapose.errors import InputError

__all__ = ["RING_RADIUS", "MIN_TRAVEL", "Slot", "parse_placement", "ring_slots", "reference_direction",
           "placement_transform", "apply_transform"]

#: radius (m) of the default ring of people
RING_RADIUS = 1.0
#: a take whose pelvis travels less than this (m) is oriented by its facing, not its travel
MIN_TRAVEL = 0.3
#: the pelvis must stay this far inside the cameras' action circle (m) for a radius to be accepted
_MAX_RING = 1.5


@dataclass(frozen=True)
class Slot:
    """Where one person's take goes.

    Attributes
    ----------
    centre : (2,) array
        Floor position (m) of the centre of the pelvis path.
    heading : float or None
        Direction (radians from +x, counter-clockwise) of the take's reference direction;
        None keeps the take's own orientation.
    """

    centre: np.ndarray
    heading: float | None


def ring_slots(people: int, radius: float = RING_RADIUS, travelling: list[bool] | None = None) -> list[Slot]:
    """Slots of the ``ring`` layout.

    Parameters
    ----------
    people : int
    radius : float
        Circle radius (m).
    travelling : list of bool, optional
        Per person, whether the take travels (heading along the tangent) or stays in place
        (heading towards the centre); all travelling when None.

    Returns
    -------
    list of Slot
    """
    travelling = [True] * people if travelling is None else travelling
    out = []
    for p in range(people):
        a = 2.0 * np.pi * p / people
        centre = radius * np.array([np.cos(a), np.sin(a)])
        if radius == 0.0:
            out.append(Slot(centre, None))
        else:
            out.append(Slot(centre, a + (0.5 * np.pi if travelling[p] else np.pi)))
    return out


def parse_placement(text: str, people: int) -> tuple[str, float | list[Slot]]:
    """Read a ``--placement`` value.

    Returns
    -------
    ("ring", radius) or ("slots", [Slot, ...])
        The ring's headings depend on the takes (see :func:`ring_slots`); explicit slots are
        complete. Bad text is an InputError naming ``--placement``.
    """
    text = str(text).strip()
    if text == "ring" or text.startswith("ring:"):
        r_text = text[5:] if text.startswith("ring:") else str(RING_RADIUS)
        try:
            radius = float(r_text)
        except ValueError:
            raise InputError(f"--placement ring:R needs a radius in metres, got {text!r}") from None
        if not (np.isfinite(radius) and 0.0 <= radius <= _MAX_RING):
            raise InputError(f"--placement ring:R: R must be between 0 and {_MAX_RING} m, got {text!r}")
        return "ring", radius
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != people:
        raise InputError(f"--placement: {len(parts)} slot(s) given for {people} people ({text!r}); "
                         f"give one X:Y[:DEG] per person, or ring[:R]")
    slots = []
    for part in parts:
        try:
            vals = [float(v) for v in part.split(":")]
            if len(vals) not in (2, 3) or not all(np.isfinite(vals)):
                raise ValueError
        except ValueError:
            raise InputError(f"--placement: each person is X:Y or X:Y:DEG (metres, degrees), or use ring[:R]; "
                             f"got {part!r}") from None
        if np.hypot(vals[0], vals[1]) > _MAX_RING:
            raise InputError(f"--placement: {part!r} is outside the cameras' {_MAX_RING} m action circle")
        slots.append(Slot(np.array(vals[:2]), np.radians(vals[2]) if len(vals) == 3 else None))
    return "slots", slots


def reference_direction(joints: np.ndarray) -> tuple[float, bool]:
    """The angle (radians from +x) a take is oriented by, and whether it travels.

    Parameters
    ----------
    joints : (F, 15, 3) array
        Metres, z up.

    Returns
    -------
    angle : float
        Of the travel (first to last pelvis) when it is at least ``MIN_TRAVEL`` m, else of the
        median facing ``(l_hip - r_hip) x z``.
    travelling : bool
    """
    joints = np.asarray(joints, float)
    travel = joints[-1, 0, :2] - joints[0, 0, :2]
    if float(np.linalg.norm(travel)) >= MIN_TRAVEL:
        return float(np.arctan2(travel[1], travel[0])), True
    across = joints[:, 9] - joints[:, 12]  # l_hip - r_hip
    fwd = np.cross(across, np.array([0.0, 0.0, 1.0]))[:, :2]
    fwd = np.median(fwd / np.maximum(np.linalg.norm(fwd, axis=1, keepdims=True), 1e-12), axis=0)
    return float(np.arctan2(fwd[1], fwd[0])), False


def placement_transform(joints: np.ndarray, slot: Slot) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``(R (3, 3), t (3,))`` that puts a take in its slot: ``x' = R x + t``.

    ``joints (F, 15, 3)`` (z up, on the floor); see the module docstring for the rule.
    """
    joints = np.asarray(joints, float)
    phi = 0.0 if slot.heading is None else slot.heading - reference_direction(joints)[0]
    cs, sn = np.cos(phi), np.sin(phi)
    R = np.array([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]])
    path = joints[:, 0, :2] @ R[:2, :2].T
    lo, hi = path.min(0), path.max(0)
    t = np.array([*(np.asarray(slot.centre, float) - 0.5 * (lo + hi)), 0.0])
    return R, t


def apply_transform(joints: np.ndarray, transform: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """``joints (..., 3)`` moved by ``(R, t)``: ``R x + t``."""
    R, t = transform
    return np.asarray(joints, float) @ R.T + t
