"""Procedural motions of the synthetic studio: :func:`walk`, :func:`wave` and :func:`bump`.

Built as 22-parameter sequences (conventions: torso centre and rotation vector, then
wrist/ankle in the torso frame and swivel per limb), z up, floor at 0, the action inside
the studio's 1.5 m circle around the origin; :func:`stratapose.synth.motions.make_motion`
turns them into joints. See ``docs/motion.md`` for the gait model and every constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stratapose.body import kinematics
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.geometry.rotation import matrix_to_rotvec
from stratapose.synth.retarget import ankle_height

__all__ = ["HEIGHTS", "IDS", "WAVE_SPACING", "walk", "wave", "bump"]

HEIGHTS = (1.72, 1.65, 1.80, 1.58)  # statures of the first to fourth person (m)
IDS = ("alice", "bob", "carol", "dave")
WAVE_SPACING = (0.8, 0.8, 1.1, 1.1)  # wavers' distance from the origin by number of people - 1 (m)
G = 9.81

# Gait, as fractions of a gait cycle (heel strike of that foot at 0).
FOOT_FLAT, HEEL_OFF, TOE_OFF = 0.10, 0.35, 0.60
HEEL_STRIKE_AHEAD = 0.42  # flat-foot ankle ahead of the hip at heel strike, in step lengths
HEEL_PIVOT = 0.03  # ankle to the back of the heel, in statures
HEEL_PITCH = np.radians(20.0)  # toes up at heel strike
TOE_PIVOT = 0.08  # ankle to the ball of the foot, in statures
ROCKER = np.radians(65.0)  # heel up at toe off
LIFT = 0.05  # extra ankle clearance in swing (m)
STEP_WIDTH = 0.35  # ankle track half-spacing, in hip widths
BOB, SWAY = 0.02, 0.015  # pelvis vertical and lateral amplitude (m)
MID_STANCE_REACH = 0.985  # hip-ankle distance at mid stance, in leg lengths
STAND_REACH, STAND_AHEAD = 0.995, 0.05  # standing: nearly straight legs, ankles 5 cm ahead of the hips
REACH_MARGIN = 0.004  # never ask IK for more than leg length minus this (m)
RAMP = 0.5  # seconds to start or stop walking (speed and gait amplitude ramp together)
STAND_LEAN = np.radians(1.0)  # forward lean standing (walking: 3 degrees)
IDLE_SWAY = 0.012  # standing weight shift, pelvis to the side (m)
BUMP_SPEED = (1.1, 1.3)  # walking speed of the bump (m/s)
BUMP_REACH = (1.15, 1.30)  # furthest pelvis position along the line from the crossing (m)


# ------------------------------------------------------------------ geometry helpers


def _elem(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotations (F, 3, 3) by ``angle`` (F,) about coordinate ``axis``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(angle.shape + (3, 3))
    i, j, k = axis, (axis + 1) % 3, (axis + 2) % 3
    m[..., i, i] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def _torso_rotation(heading, yaw=0.0, lean=0.0, bank=0.0) -> np.ndarray:
    """Torso rotations (F, 3, 3), z-up world: facing ``heading`` (radians from +x,
    counter-clockwise), then ``yaw`` about the torso's up, ``lean`` forward,
    ``bank`` about the forward axis (positive tilts the up axis to the right)."""
    heading = np.asarray(heading, dtype=float)
    fwd = np.stack([np.cos(heading), np.sin(heading), np.zeros_like(heading)], -1)
    up = np.broadcast_to([0.0, 0.0, 1.0], fwd.shape)
    base = np.stack([np.cross(up, fwd), up, fwd], -1)  # columns: left, up, forward
    f = heading.shape
    turn, tip, tilt = (_elem(axis, np.broadcast_to(a, f)) for axis, a in ((1, yaw), (0, lean), (2, bank)))
    return base @ turn @ tip @ tilt


def _smooth(w: np.ndarray) -> np.ndarray:
    return w * w * (3.0 - 2.0 * w)


@dataclass(frozen=True)
class _Path:
    """A planar path of constant curvature ``kappa`` (1/m, > 0 turns left), z-up."""

    start: np.ndarray
    heading: float
    kappa: float = 0.0

    def angle(self, s):
        return self.heading + self.kappa * np.asarray(s, dtype=float)

    def point(self, s, lateral=0.0) -> np.ndarray:
        """Points (..., 3) at arc length ``s``, ``lateral`` metres to the left, on the floor."""
        s = np.asarray(s, dtype=float)
        h = self.angle(s)
        if self.kappa == 0.0:
            xy = self.start + s[..., None] * np.array([np.cos(self.heading), np.sin(self.heading)])
        else:
            d = np.stack([np.sin(h) - np.sin(self.heading), np.cos(self.heading) - np.cos(h)], -1)
            xy = self.start + d / self.kappa
        xy = xy + np.asarray(lateral)[..., None] * np.stack([-np.sin(h), np.cos(h)], -1)
        return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], -1)


def _ramp_integral(x: np.ndarray) -> np.ndarray:
    """Integral of ``_smooth(clip(w, 0, 1))`` from -inf to ``x``: 0, x^3 - x^4/2, x - 1/2."""
    c = np.clip(x, 0.0, 1.0)
    return np.where(x > 1.0, x - 0.5, c**3 - 0.5 * c**4)


@dataclass(frozen=True)
class _Speed:
    """Walking speed over time: standing before ``start`` and after ``stop``,
    ``speed`` m/s in between, with smooth-step ramps of ``ramp`` seconds inside
    the window (needs ``stop - start >= 2 ramp``). Infinite ``start``/``stop``
    walk throughout. Arc length is measured from its value at time ``zero``."""

    speed: float
    start: float = -np.inf
    stop: float = np.inf
    zero: float = 0.0
    ramp: float = RAMP

    def amplitude(self, t) -> np.ndarray:
        """Fraction (...) of the walking speed and gait at times ``t`` (...), in [0, 1]."""
        t = np.asarray(t, dtype=float)
        up = _smooth(np.clip((t - self.start) / self.ramp, 0.0, 1.0))
        down = _smooth(np.clip((self.stop - t) / self.ramp, 0.0, 1.0))
        return up * down

    def _distance(self, t: np.ndarray) -> np.ndarray:
        r = self.ramp
        return r * (_ramp_integral((t - self.start) / r) - _ramp_integral((t - self.stop) / r + 1.0))

    def arc(self, t) -> np.ndarray:
        """Distance walked (...) at times ``t`` (...), relative to time ``zero`` (m)."""
        t = np.asarray(t, dtype=float)
        if np.isinf(self.start) and np.isinf(self.stop):
            return self.speed * (t - self.zero)
        return self.speed * (self._distance(t) - self._distance(np.asarray(self.zero, dtype=float)))


# ------------------------------------------------------------------ limbs


def _arm(person: Person, side: int, flex, abduct, elbow, plane: str = "sagittal"):
    """Wrist target (F, 3) and swivel (F,) of one arm, in the torso frame.

    ``side`` +1 left, -1 right. ``sagittal``: ``flex`` swings the upper arm
    forward from hanging, ``abduct`` turns it outwards. ``coronal``: ``flex``
    raises it sideways (0 down, pi up) in a plane turned ``abduct`` forward.
    ``elbow`` bends the forearm further the same way.
    """
    l1, l2 = person.lengths["upper_arm"], person.lengths["forearm"]
    shoulder = person.torso_joints()["l_shoulder" if side > 0 else "r_shoulder"]

    def direction(a):
        if plane == "sagittal":
            return np.stack([side * np.sin(abduct) * np.ones_like(a), -np.cos(abduct) * np.cos(a),
                             np.cos(abduct) * np.sin(a)], -1)
        return np.stack([side * np.sin(a) * np.cos(abduct), -np.cos(a), np.sin(a) * np.sin(abduct)], -1)

    flex = np.asarray(flex, dtype=float)
    el = shoulder + l1 * direction(flex)
    wr = el + l2 * direction(flex + elbow)
    swivel = kinematics.swivel_angle(shoulder, wr, el, kinematics.ARM_REFERENCE, kinematics.FALLBACK_REFERENCE)
    return wr, swivel


def _assemble(person: Person, pelvis, R, ankles, arms) -> np.ndarray:
    """Parameters (F, 22) from world pelvis (F, 3), torso rotation (F, 3, 3),
    world ankles (F, 2, 3) (left, right; knees forward) and arms [(target, swivel)] x2."""
    half = 0.5 * person.lengths["torso"]
    centre = pelvis + R[:, :, 1] * half
    out = np.zeros(pelvis.shape[:1] + (22,))
    out[:, 0:3] = centre
    out[:, 3:6] = matrix_to_rotvec(R)
    for k, (target, swivel) in enumerate(arms):
        out[:, 6 + 4 * k : 9 + 4 * k] = target
        out[:, 9 + 4 * k] = swivel
    for k in range(2):
        out[:, 14 + 4 * k : 17 + 4 * k] = np.einsum("fji,fj->fi", R, ankles[:, k] - centre)
        out[:, 17 + 4 * k] = 0.0
    return out


def _pelvis_lift(person: Person, pelvis, R, ankles, preferred):
    """Height to add to ``pelvis`` (F, 3): ``preferred`` (scalar or (F,)), lowered by
    one constant where needed so that no hip is ever further from its ankle than the
    leg reaches (world ankles (F, 2, 3), torso rotations R (F, 3, 3))."""
    reach = person.lengths["thigh"] + person.lengths["shin"] - REACH_MARGIN
    hw = 0.5 * person.lengths["hip_width"]
    over = 0.0
    for k, sign in enumerate((1.0, -1.0)):
        d = pelvis + sign * hw * R[:, :, 0] - ankles[:, k]
        horiz2 = d[:, 0] ** 2 + d[:, 1] ** 2
        if np.any(horiz2 >= reach**2):
            raise InputError("motion: an ankle is out of the leg's reach (gait constants are inconsistent)")
        over = max(over, float(np.max(preferred - (np.sqrt(reach**2 - horiz2) - d[:, 2]))))
    return preferred - over


# ------------------------------------------------------------------ gait


def _gait(person: Person, t, path: _Path, pace: _Speed, cadence: float, phase: float,
          yaw=0.0, inner_arm: np.ndarray | None = None, sway=0.0, tilt=0.0) -> np.ndarray:
    """Walking parameters (F, 22) at times ``t`` (F,) along ``path``, ``cadence`` steps/s.

    ``pace`` gives the distance walked and the gait amplitude ``a`` in [0, 1]
    at each time: step length follows the distance, and heel and toe rockers,
    foot lift, pelvis bob and sway, torso lean and twist and arm swing scale
    with ``a``; at ``a = 0`` the person stands, feet side by side (the feet keep
    the gait clock but every step has zero length and lift). Each stance uses
    the amplitude and position at its own mid stance, so a foot on the floor
    never slides. ``yaw`` (F,) or scalar turns the torso about its up axis on
    top of the path heading; ``inner_arm`` (F,) in [0, 1] damps the right arm's
    swing and draws it in (1 = held in, for the bump); ``sway`` (F,) shifts the
    pelvis to the left (m) and ``tilt`` (F,) banks the torso (radians), for
    standing idle.
    """
    t = np.asarray(t, dtype=float)
    H = person.height
    a_h = ankle_height(H)
    fc = 0.5 * cadence  # gait cycles per second
    u_mid = 0.5 * HEEL_STRIKE_AHEAD  # heel strike to mid stance, in cycles
    f, e = TOE_PIVOT * H, HEEL_PIVOT * H
    hw = person.lengths["hip_width"]
    ankles = np.empty(t.shape + (2, 3))
    for k, (side, offset) in enumerate(((1.0, 0.0), (-1.0, 0.5))):
        p = fc * t + phase + offset
        cyc = np.floor(p)
        u = p - cyc
        # this stance (c) and the next (n): mid-stance amplitude, ankle position along
        # the path and track offset (standing: wider, a little ahead of the hips)
        mid_c = (cyc + u_mid - phase - offset) / fc
        mid_n = mid_c + 1.0 / fc
        a_c, a_n = pace.amplitude(mid_c), pace.amplitude(mid_n)
        s_c = pace.arc(mid_c) + (1.0 - a_c) * STAND_AHEAD
        s_n = pace.arc(mid_n) + (1.0 - a_n) * STAND_AHEAD
        n_c = side * (a_c * STEP_WIDTH * hw + (1.0 - a_c) * (0.5 * hw + 0.04))
        n_n = side * (a_n * STEP_WIDTH * hw + (1.0 - a_n) * (0.5 * hw + 0.04))
        scale = 1.0 / (1.0 - path.kappa * n_c)  # pelvis arc per metre along this track
        # heel rocker (toes come down about the heel), foot flat, forefoot rocker
        # (the heel rises about the ball of the foot), then swing; (fwd, up) is the
        # ankle relative to the flat-foot ankle of this stance, along the track
        beta = HEEL_PITCH * a_c * (1.0 - _smooth(np.clip(u / FOOT_FLAT, 0.0, 1.0)))
        w = np.clip((u - HEEL_OFF) / (TOE_OFF - HEEL_OFF), 0.0, 1.0)
        alpha = ROCKER * a_c * w * w
        fwd = np.where(u < FOOT_FLAT, -(e * (1 - np.cos(beta)) + a_h * np.sin(beta)),
                       f * (1 - np.cos(alpha)) + a_h * np.sin(alpha))
        up = np.where(u < FOOT_FLAT, e * np.sin(beta) + a_h * np.cos(beta), f * np.sin(alpha) + a_h * np.cos(alpha))
        # swing: Hermite from the toe-off state to the next heel strike (at rest)
        a1, b0 = ROCKER * a_c, HEEL_PITCH * a_n
        dadu = 2 * a1 / (TOE_OFF - HEEL_OFF)
        m_fwd = (f * np.sin(a1) + a_h * np.cos(a1)) * dadu * (1 - TOE_OFF)
        m_up = (f * np.cos(a1) - a_h * np.sin(a1)) * dadu * (1 - TOE_OFF)
        fwd1, up1 = f * (1 - np.cos(a1)) + a_h * np.sin(a1), f * np.sin(a1) + a_h * np.cos(a1)
        fwd0, up0 = (s_n - s_c) / scale - (e * (1 - np.cos(b0)) + a_h * np.sin(b0)), e * np.sin(b0) + a_h * np.cos(b0)
        v = np.clip((u - TOE_OFF) / (1 - TOE_OFF), 0.0, 1.0)
        h00, h10, h01 = 2 * v**3 - 3 * v**2 + 1, v**3 - 2 * v**2 + v, -2 * v**3 + 3 * v**2
        swing_fwd = h00 * fwd1 + h10 * m_fwd + h01 * fwd0
        swing_up = h00 * up1 + h10 * m_up + h01 * up0 + LIFT * 0.5 * (a_c + a_n) * np.sin(np.pi * v)
        in_swing = u >= TOE_OFF
        along = s_c + scale * np.where(in_swing, swing_fwd, fwd)
        lateral = np.where(in_swing, n_c + (n_n - n_c) * _smooth(v), n_c)
        ankles[:, k] = path.point(along, lateral)
        ankles[:, k, 2] = np.where(in_swing, swing_up, up)
    a = pace.amplitude(t)
    s = pace.arc(t)
    speed = pace.speed * a
    pl = fc * t + phase  # left foot's phase
    lateral = a * SWAY * np.cos(2 * np.pi * (pl - u_mid)) + sway
    pelvis = path.point(s, lateral)
    pelvis[:, 2] = a * BOB * np.cos(4 * np.pi * (pl - u_mid))
    heading = path.angle(s)
    yaw = np.broadcast_to(yaw, t.shape) - a * np.radians(3.0) * np.cos(2 * np.pi * pl)
    bank = -0.4 * np.arctan(path.kappa * speed**2 / G) + tilt
    R = _torso_rotation(heading, yaw, STAND_LEAN + a * (np.radians(3.0) - STAND_LEAN), bank)
    leg = person.lengths["thigh"] + person.lengths["shin"]
    preferred = a_h + (a * MID_STANCE_REACH + (1 - a) * STAND_REACH) * leg - a * BOB
    pelvis[:, 2] += _pelvis_lift(person, pelvis, R, ankles, preferred)
    # arms swing against the legs: the left arm is forward when the right foot strikes;
    # standing, they hang relaxed with the elbows bent 20 degrees
    amp = np.radians(18.0) * min(pace.speed / 1.3, 1.2) * a
    swing_l = np.cos(2 * np.pi * (pl - 0.5))
    swing_r = np.cos(2 * np.pi * pl)
    hold = np.zeros_like(t) if inner_arm is None else np.asarray(inner_arm, dtype=float)
    bend = np.radians(12.0)
    arms = [
        _arm(person, +1, np.radians(4.0) + amp * swing_l, np.radians(8.0),
             np.radians(14.0) + bend * (a * (1 + swing_l) + 0.5 * (1 - a))),
        _arm(person, -1, np.radians(4.0) + amp * (1 - 0.8 * hold) * swing_r, np.radians(8.0) * (1 - 0.6 * hold),
             np.radians(14.0) + bend * (a * (1 + swing_r) + 0.5 * (1 - a)) + np.radians(40.0) * hold),
    ]
    return _assemble(person, pelvis, R, ankles, arms)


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
