"""The procedural ``exit`` motion of the synthetic studio: walk out of the capture volume and back.

Each person starts standing near the studio centre, walks straight out through the
backdrop (:data:`~stratapose.synth.studio.WALL_RADIUS`, where the renderer hides what lies
beyond it), stands out of every camera's view, turns round there (unseen) and walks back
to where they started. Person ``p`` of ``P`` leaves along the heading ``EXIT_HEADING + 2 pi
p / P`` (between the first two cameras of a 5-camera ring for the first person) from
``START_RADIUS[P - 1]`` m off the centre along that heading. Timing, for a take of ``T =
F / fps`` seconds: standing ``STAND`` s, walking out until ``T / 2 - DWELL / 2``, standing
beyond the backdrop, walking back from ``T / 2 + DWELL / 2`` to ``T - STAND``; the walking
speed is whatever covers ``OUT_DISTANCE`` m from the start in that window (with the gait's
ramps). It must lie within ``SPEED_RANGE`` m/s, which sets the shortest and longest take
(at 25 fps: 226 to 376 frames).

The turn is one frame's cut between the outward and the return gait, made at ``T / 2``,
while the person is out of view. Frames where a person is seen by no camera are written
as absent in the truth (:func:`stratapose.synth.writer.write_scene`).
"""

from __future__ import annotations

import numpy as np

from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.synth.gait import RAMP, _gait, _Path, _Speed

__all__ = ["EXIT_HEADING", "OUT_DISTANCE", "DWELL", "STAND", "SPEED_RANGE", "START_RADIUS", "exit_motion",
           "frame_limits"]

#: heading (radians from +x) of the first person's way out: between cameras 0 and 1 of a 5-ring
EXIT_HEADING = np.pi / 5
#: distance (m) walked out from the start; the pelvis ends this far beyond the start, past the backdrop
OUT_DISTANCE = 6.0
#: seconds spent standing beyond the backdrop (half before the turn, half after)
DWELL = 1.6
#: seconds standing at the start and at the end of the take
STAND = 0.2
#: allowed walking speeds (m/s)
SPEED_RANGE = (1.0, 2.0)
#: start distance from the centre (m) by number of people - 1
START_RADIUS = (0.0, 0.7, 0.8, 0.9)


def _window(num_frames: int, fps: float) -> float:
    """Seconds of each walking window (out, and back) of a take of ``num_frames`` at ``fps``."""
    return 0.5 * (num_frames - 1) / fps - 0.5 * DWELL - STAND


def _speed(window: float) -> float:
    return OUT_DISTANCE / (window - RAMP) if window > 2 * RAMP else np.inf


def frame_limits(fps: float) -> tuple[int, int]:
    """The fewest and most frames an ``exit`` take may have at ``fps`` (walking speed within
    ``SPEED_RANGE``)."""
    lo = int(np.ceil((2.0 * (OUT_DISTANCE / SPEED_RANGE[1] + RAMP + 0.5 * DWELL + STAND)) * fps + 1 - 1e-9))
    hi = int(np.floor((2.0 * (OUT_DISTANCE / SPEED_RANGE[0] + RAMP + 0.5 * DWELL + STAND)) * fps + 1 + 1e-9))
    return lo, hi


def exit_motion(people: int, num_frames: int, fps: float, rng: np.random.Generator,
                heights, ids, cadence_of, own_cadence) -> tuple[np.ndarray, list[Person]]:
    """Parameters (F, P, 22) and person models of the ``exit`` take.

    Parameters
    ----------
    people, num_frames, fps : the take (``num_frames`` within :func:`frame_limits`).
    rng : numpy.random.Generator
        Cadence and gait phases.
    heights, ids : statures (m) and ids of the people (``procedural.HEIGHTS``, ``IDS``).
    cadence_of : callable ``(speed, rng) -> steps/s`` of a 1.72 m person (``procedural``'s rule).
    own_cadence : callable ``(cadence, person) -> steps/s`` of that person.

    Raises
    ------
    InputError
        Naming ``--num-frames`` when the take is too short or too long for a walk out and back.
    """
    window = _window(num_frames, fps)
    speed = _speed(window)
    if not SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]:
        lo, hi = frame_limits(fps)
        raise InputError(f"--motion exit: --num-frames must be {lo} to {hi} at {fps:g} fps (a walk of "
                         f"{OUT_DISTANCE:g} m out through the backdrop and back at {SPEED_RANGE[0]:g}-"
                         f"{SPEED_RANGE[1]:g} m/s), got {num_frames}")
    t = np.arange(num_frames) / float(fps)
    half = 0.5 * (num_frames - 1) / fps
    cadence = cadence_of(speed, rng)
    params, persons = [], []
    for p in range(people):
        person = Person.from_height(ids[p], heights[p])
        persons.append(person)
        heading = EXIT_HEADING + 2.0 * np.pi * p / people
        d = np.array([np.cos(heading), np.sin(heading)])
        start = START_RADIUS[people - 1] * d
        own = own_cadence(cadence, person)
        phase = rng.uniform(0, 1)
        out = _gait(person, t, _Path(start, heading), _Speed(speed, STAND, STAND + window, zero=0.0), own, phase)
        back_from = half + 0.5 * DWELL
        back = _gait(person, t, _Path(start + OUT_DISTANCE * d, heading + np.pi),
                     _Speed(speed, back_from, back_from + window, zero=back_from), own, phase)
        params.append(np.where((t < half)[:, None], out, back))
    return np.stack(params, 1), persons
