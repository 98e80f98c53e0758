"""Procedural motions of the synthetic studio: :func:`walk`, :func:`wave`, :func:`bump` and
:func:`exit_and_return` (in :mod:`stratapose.synth.exit`).

Built as 22-parameter sequences (conventions: torso centre and rotation vector, then
wrist/ankle in the torso frame and swivel per limb), z up, floor at 0, the action inside
the studio's 1.5 m circle around the origin; :func:`stratapose.synth.motions.make_motion`
turns them into joints. The gait and standing model they share is :mod:`stratapose.synth.gait`;
see ``docs/motion.md`` for it and every constant.
"""

from __future__ import annotations

import numpy as np

from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.synth.gait import (RAMP, STAND_AHEAD, STAND_REACH, _arm, _assemble, _gait, _Path, _pelvis_lift, _Speed,
                                   _torso_rotation)
from stratapose.synth.retarget import ankle_height

__all__ = ["HEIGHTS", "IDS", "WAVE_SPACING", "walk", "wave", "bump", "exit_and_return"]

HEIGHTS = (1.72, 1.65, 1.80, 1.58)  # statures of the first to fourth person (m)
IDS = ("alice", "bob", "carol", "dave")
WAVE_SPACING = (0.8, 0.8, 1.1, 1.1)  # wavers' distance from the origin by number of people - 1 (m)
IDLE_SWAY = 0.012  # standing weight shift, pelvis to the side (m)
BUMP_SPEED = (1.1, 1.3)  # walking speed of the bump (m/s)
BUMP_REACH = (1.15, 1.30)  # furthest pelvis position along the line from the crossing (m)


def _cadence(speed: float, rng: np.random.Generator) -> float:
    """Steps per second of a 1.72 m person: 1.85-1.93 at 1.3 m/s, fewer when slower."""
    return float(rng.uniform(1.85, 1.93) * (speed / 1.3) ** 0.45)


def _own_cadence(cadence: float, person: Person) -> float:
    """A shorter person takes more, shorter steps at the same speed."""
    return cadence * float(np.sqrt(HEIGHTS[0] / person.height))


# ------------------------------------------------------------------ motions


def _times(num_frames: int, fps: float) -> np.ndarray:
    return np.arange(num_frames) / float(fps)


def walk(people: int, num_frames: int, fps: float, rng: np.random.Generator) -> tuple[np.ndarray, list[Person]]:
    """A walk counter-clockwise round a circle about the origin (radius 1.25-1.45 m,
    1.25-1.35 m/s). With P people, person ``p`` starts ``2 pi p / P`` further round the same
    circle (a rotated copy of the first person's path, at the same speed and cadence; own
    stature and gait phase): two walk on opposite sides. Returns params (F, P, 22)."""
    radius = rng.uniform(1.25, 1.45)
    speed = rng.uniform(1.25, 1.35)
    cadence = _cadence(speed, rng)
    start = rng.uniform(0, 2 * np.pi)
    phases = rng.uniform(0, 1, size=people)
    t = _times(num_frames, fps)
    persons, params = [], []
    for p in range(people):
        a = start + p * (2 * np.pi / people)
        path = _Path(radius * np.array([np.cos(a), np.sin(a)]), a + np.pi / 2, 1.0 / radius)
        person = Person.from_height(IDS[p], HEIGHTS[p])
        persons.append(person)
        params.append(_gait(person, t, path, _Speed(speed), _own_cadence(cadence, person), phases[p]))
    return np.stack(params, 1), persons


def wave(people: int, num_frames: int, fps: float, rng: np.random.Generator) -> tuple[np.ndarray, list[Person]]:
    """Standing and waving both arms sideways at 0.9-1.1 Hz (hands over the head at
    the top of each wave), with torso sway. With P people, person ``p`` stands at angle
    ``facing + 2 pi p / P + pi`` on a circle about the origin (``WAVE_SPACING``: 0.8 m for two,
    1.1 m for three or four) facing its centre (a rotated copy, own stature, wave rate and
    phases): two stand 1.6 m apart facing each other."""
    t = _times(num_frames, fps)
    persons, params = [], []
    facing = rng.uniform(0, 2 * np.pi)
    for p in range(people):
        person = Person.from_height(IDS[p], HEIGHTS[p])
        persons.append(person)
        freq = rng.uniform(0.9, 1.1)
        ph = rng.uniform(0, 2 * np.pi, size=4)
        heading = facing + p * (2 * np.pi / people)
        spacing = WAVE_SPACING[people - 1]
        where = np.zeros(3) if people == 1 else -spacing * np.array([np.cos(heading), np.sin(heading), 0.0])
        tilt = np.radians(2.5) * np.sin(2 * np.pi * 0.5 * t + ph[1])
        yaw = np.radians(8.0) * np.sin(2 * np.pi * 0.2 * t + ph[2])
        R = _torso_rotation(np.full(t.shape, heading), yaw, np.radians(2.0), tilt)
        left = np.array([-np.sin(heading), np.cos(heading), 0.0])
        pelvis = where + (0.015 * np.sin(2 * np.pi * 0.5 * t + ph[1]))[:, None] * left
        n = 0.5 * person.lengths["hip_width"] + 0.04
        a_h = ankle_height(person.height)
        ahead = STAND_AHEAD * np.array([np.cos(heading), np.sin(heading), 0.0])
        ankles = np.stack([where + ahead + n * left, where + ahead - n * left], 0)[None].repeat(len(t), 0)
        ankles[..., 2] = a_h
        leg = person.lengths["thigh"] + person.lengths["shin"]
        pelvis = pelvis + [0, 0, _pelvis_lift(person, pelvis, R, ankles, a_h + STAND_REACH * leg)]
        arms = []
        for side, shift in ((1, 0.0), (-1, np.pi)):
            raise_ = np.radians(100.0) + np.radians(55.0) * np.sin(2 * np.pi * freq * t + ph[0] + shift)
            bend = np.radians(20.0) + np.radians(10.0) * np.sin(2 * np.pi * freq * t + ph[0] + shift + ph[3])
            arms.append(_arm(person, side, raise_, np.radians(15.0), bend, plane="coronal"))
        params.append(_assemble(person, pelvis, R, ankles, arms))
    return np.stack(params, 1), persons


def bump(people: int, num_frames: int, fps: float, rng: np.random.Generator) -> tuple[np.ndarray, list[Person]]:
    """Two people walk towards and past each other on parallel lines 0.40-0.46 m
    apart, crossing at the origin at the middle of the take, turning their chests
    away from each other and drawing in the inner arm as they pass.

    They walk at 1.1-1.3 m/s (``BUMP_SPEED``). A take short enough to walk
    throughout within 1.30 m of the crossing is; a longer one starts and ends
    standing (idle sway), with ``RAMP`` seconds to start and to stop, each person
    stopping ``BUMP_REACH`` (1.15-1.30 m, their own) along their line from the
    crossing. So the pelvis stays within 1.4 m of the origin at any take length."""
    if people != 2:
        raise InputError(f"motion 'bump' needs two people, got {people}")
    t = _times(num_frames, fps)
    t_c = 0.5 * t[-1]
    gap = rng.uniform(0.40, 0.46)
    speed = rng.uniform(*BUMP_SPEED)
    cadence = _cadence(speed, rng)
    heading = rng.uniform(0, 2 * np.pi)
    d = np.array([np.cos(heading), np.sin(heading)])
    left = np.array([-d[1], d[0]])
    persons, params = [], []
    for p in range(2):
        sign = 1.0 if p == 0 else -1.0
        reach = rng.uniform(*BUMP_REACH)
        half = reach / speed + 0.5 * RAMP  # from the crossing to standing still, in seconds
        if speed * t_c <= BUMP_REACH[1]:
            half = max(half, t_c + RAMP)  # a short take is walked throughout
        pace = _Speed(speed, t_c - half, t_c + half, zero=t_c)
        path = _Path(sign * 0.5 * gap * left, heading + (0.0 if p == 0 else np.pi))
        a = pace.amplitude(t)
        contact = a * np.exp(-((pace.arc(t) / 0.9) ** 2))  # 1 at the crossing, ~0 a metre away
        # standing idle: a slow weight shift from foot to foot, the trunk leaning against
        # it, and a slight turn of the chest
        f_idle, ph = rng.uniform(0.2, 0.35), rng.uniform(0, 2 * np.pi, size=2)
        shift = np.sin(2 * np.pi * f_idle * t + ph[0])
        person = Person.from_height(IDS[p], HEIGHTS[p])
        persons.append(person)
        params.append(_gait(person, t, path, pace, _own_cadence(cadence, person), rng.uniform(0, 1),
                            yaw=np.radians(25.0) * contact + (1 - a) * np.radians(2.0) * np.sin(
                                2 * np.pi * 0.6 * f_idle * t + ph[1]),
                            inner_arm=contact, sway=(1 - a) * IDLE_SWAY * shift,
                            tilt=(1 - a) * np.radians(1.0) * shift))
    return np.stack(params, 1), persons


def exit_and_return(people: int, num_frames: int, fps: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, list[Person]]:
    """Walk straight out through the studio's backdrop, stand unseen, turn and walk back
    (``--motion exit``; :mod:`stratapose.synth.exit` has the path and timing). Returns params
    (F, P, 22)."""
    from stratapose.synth.exit import exit_motion

    return exit_motion(people, num_frames, fps, rng, HEIGHTS, IDS, _cadence, _own_cadence)
