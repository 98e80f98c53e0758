"""``redness``: an example third-party cue for stratapose.

The cue asks, per camera, what fraction of a part's camera-facing surface
points land on a pixel that cannot be the body: a pixel outside that camera's
silhouette, or one whose *redness* ``R - B`` (8-bit BGR) is below
``min_redness`` (strongly blue, like a blue screen). Skin and every synth
garment have ``R - B`` above about -10; the synth blue screen about -200.

It is registered through the entry-point group ``stratapose``::

    [project.entry-points.stratapose]
    redness = "stratapose_redness"

and chosen in ``tracker.toml``::

    [tracker]
    cues = ["overlap", "edge-dt", "colour", "redness"]
    [weights]
    redness = 0.5
    [cue.redness]
    points_per_part = 64
    min_redness = -40

The cue follows the protocol of ``docs/plugins.md``: ``prepare_frame`` once per
frame, ``evaluate`` once per layer with every person's particles at once, and
float32 ``(sums, counts)`` shaped (people, particles, parts, cameras). It is NumPy
throughout, vectorised over particles and points (loops run over people, the
layer's parts, their segments and the cameras only).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stratapose.plugin.context import CueContext, FrameData, ParticleBatch
from stratapose.errors import InputError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import CueRecord

__version__ = "0.1"

#: Settings of ``[cue.redness]`` and their defaults.
DEFAULTS: dict[str, Any] = {"points_per_part": 64, "min_redness": -40.0, "facing_only": True}

#: Every cue made by :func:`make_redness`, in order (so a test or a notebook can inspect
#: the call counts of the cue a ``stratapose track`` run used).
INSTANCES: list["RednessCue"] = []


def parse_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``[cue.redness]`` merged over :data:`DEFAULTS`.

    Raises
    ------
    InputError
        For an unknown key or a value of the wrong type or range, naming the key.
    """
    unknown = sorted(set(settings) - set(DEFAULTS))
    if unknown:
        raise InputError(f"config [cue.redness]: unknown keys {unknown}; expected some of {sorted(DEFAULTS)}")
    out = {**DEFAULTS, **settings}
    n = out["points_per_part"]
    if not (isinstance(n, int) and not isinstance(n, bool) and 8 <= n <= 4096):
        raise InputError(f"config [cue.redness]: points_per_part must be an integer in 8..4096, got {n!r}")
    r = out["min_redness"]
    if not (isinstance(r, (int, float)) and not isinstance(r, bool) and -255 <= r <= 255):
        raise InputError(f"config [cue.redness]: min_redness must be a number in -255..255 (R - B), got {r!r}")
    if not isinstance(out["facing_only"], bool):
        raise InputError(f"config [cue.redness]: facing_only must be true or false, got {out['facing_only']!r}")
    out["min_redness"] = float(r)
    return out


def bad_pixels(image: np.ndarray, silhouette: np.ndarray, min_redness: float) -> np.ndarray:
    """Pixels that cannot be the body, (h, w) bool.

    Parameters
    ----------
    image : (h, w, 3) uint8 BGR
    silhouette : (h, w) uint8 0/1
    min_redness : pixels with ``R - B < min_redness`` are bad, as are pixels outside the silhouette.
    """
    redness = image[..., 2].astype(np.int16) - image[..., 0].astype(np.int16)
    return (silhouette == 0) | (redness < min_redness)


def pose(R: np.ndarray, t: np.ndarray, points: np.ndarray, normals: np.ndarray,
         segment: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points and normals of one part for every particle.

    Parameters
    ----------
    R : (N, 13, 3, 3), t : (N, 13, 3)
        Segment-to-world frames.
    points, normals : (M, 3) in the frames of their segments; segment : (M,) segment indices.

    Returns
    -------
    X, normal : (N, M, 3) float64
    """
    n, m = R.shape[0], len(points)
    X = np.empty((n, m, 3))
    normal = np.empty((n, m, 3))
    for s in np.unique(segment):  # a part has at most three segments
        sel = segment == s
        X[:, sel] = np.matmul(R[:, s], points[sel].T).transpose(0, 2, 1) + t[:, s, None, :]
        normal[:, sel] = np.matmul(R[:, s], normals[sel].T).transpose(0, 2, 1)
    return X, normal


class RednessCue:
    """Per camera, the fraction of camera-facing surface points on bad pixels (:func:`bad_pixels`).

    Parameters
    ----------
    context : CueContext
        The run's cameras and people (the cue keeps ``rig`` and a surface grid per person).
    settings : dict
        ``[cue.redness]``: ``points_per_part`` (64), ``min_redness`` (-40, in 8-bit R - B),
        ``facing_only`` (true: skip points whose normal faces away from the camera).

    Attributes
    ----------
    prepared : list of int
        The frame of every ``prepare_frame`` call, in order.
    evaluated : list of (int, int)
        ``(frame, layer)`` of every ``evaluate`` call, in order.
    """

    def __init__(self, context: CueContext, settings: dict[str, Any]) -> None:
        self.settings = parse_settings(settings)
        self.rig = context.rig
        n = self.settings["points_per_part"]
        # per person, per part of its body model: points (M, 3), normals (M, 3) in segment
        # frames, segment (M,)
        self.grids = [body.surface(n) for body in context.bodies]
        self.centres = np.stack([cam.centre for cam in self.rig])  # (C, 3)
        self.bad: list[np.ndarray] | None = None
        self.frame: int | None = None
        self.prepared: list[int] = []
        self.evaluated: list[tuple[int | None, int]] = []

    @property
    def frames(self) -> int:
        """Number of ``prepare_frame`` calls."""
        return len(self.prepared)

    @property
    def layers(self) -> int:
        """Number of ``evaluate`` calls."""
        return len(self.evaluated)

    def prepare_frame(self, data: FrameData) -> None:
        """Once per frame: the bad-pixel map of every camera, each (h, w) bool."""
        r = self.settings["min_redness"]
        self.bad = [bad_pixels(img, sil, r) for img, sil in zip(data.images, data.silhouettes)]
        self.frame = int(data.frame)
        self.prepared.append(self.frame)

    def evaluate(self, batch: ParticleBatch) -> tuple[np.ndarray, np.ndarray]:
        """One layer for every person.

        Parameters
        ----------
        batch : ParticleBatch
            ``transforms (people, N, S, 12)`` float32, segment to world, R row-major then t
            (S segments of the body model); ``parts``, the layer's part indices (L of them).

        Returns
        -------
        sums, counts : (people, N, L, C) float32
            Per camera, the number of bad samples and the number of samples (points in
            front of the camera, inside its image and, with ``facing_only``, facing it).
        """
        if self.bad is None:
            raise RuntimeError("redness: evaluate called before prepare_frame")
        self.evaluated.append((self.frame, batch.layer))
        T = np.asarray(batch.transforms, np.float64)
        people, n = T.shape[:2]
        R = T[..., :9].reshape(people, n, T.shape[2], 3, 3)
        t = T[..., 9:12]
        L, C = len(batch.parts), len(self.rig)
        sums = np.zeros((people, n, L, C), np.float32)
        counts = np.zeros((people, n, L, C), np.float32)
        for p in range(people):
            for j, part in enumerate(batch.parts):
                g = self.grids[p][part]
                X, normal = pose(R[p], t[p], g.points, g.normals, g.segment)  # (N, M, 3) world
                for c, cam in enumerate(self.rig):
                    # (N, M, 3) rather than flattened: a (N*M, 3) @ (3, 3) product goes to
                    # multi-threaded BLAS, which is many times slower on a busy machine
                    uv = cam.project(X)  # (N, M, 2)
                    ok = (cam.depth(X) > 0) & cam.in_image(uv)
                    if self.settings["facing_only"]:
                        ok &= np.einsum("nmi,nmi->nm", normal, self.centres[c] - X) > 0
                    # the conventions' pixel ((int)(u + 0.5), (int)(v + 0.5)); skipped samples read pixel 0
                    col = np.where(ok, uv[..., 0] + 0.5, 0.0).astype(np.int64)
                    row = np.where(ok, uv[..., 1] + 0.5, 0.0).astype(np.int64)
                    hit = self.bad[c][row, col] & ok
                    sums[p, :, j, c] = hit.sum(axis=1)
                    counts[p, :, j, c] = ok.sum(axis=1)
        return sums, counts


def make_redness(context: CueContext, settings: dict[str, Any]) -> RednessCue:
    """The record's factory: one cue per run."""
    cue = RednessCue(context, settings)
    INSTANCES.append(cue)
    return cue


@hookimpl
def stratapose_register_cues():
    return [CueRecord(
        name="redness", factory=make_redness, per_camera=True,
        description="per camera, fraction of camera-facing surface points outside the silhouette or on blue pixels",
    )]
