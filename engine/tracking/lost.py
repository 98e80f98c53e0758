"""The ``lost`` flag that ``poses.jsonl`` reports: when the tracker says a part is lost.

The flag is only a report. The tracker's recovery (a part whose confidence stays below
``lost_fitness`` for ``lost_patience`` frames gets some particles with widened noise) keeps
its own absolute trigger, so the tracked poses do not depend on the rule chosen here.

A part's confidence (its best particle's fitness in the frame) has no common scale: on
the synthetic studio an aligned leg reads 0.2-0.5 and an aligned arm 0.02-0.3, a body model
that does not fit the performer reads lower everywhere, and real footage lower still, so a
fixed threshold flags aligned parts. Two rules, chosen by ``tracker.flag_rule``:

``"absolute"`` (the paper preset, and the tracker before 0.2)
    flagged when ``confidence < lost_fitness``.

``"relative"`` (the default)
    each part is compared with its own level in the first frames, where the pose is known
    to be right because tracking starts from ``init.json``. Two signals per part and frame:

    * ``x = log(max(confidence, 1e-4))``;
    * ``y = log(1 + spread)``, the spread being the fitness-weighted root mean square
      distance, in mm, of the part's joints across the particle set from their weighted
      mean (torso: pelvis, thorax, head, shoulders, hips; an arm: elbow and wrist; a leg:
      knee and ankle; a part of another body model: its segments' origins). A part the
      images pin down keeps a tight cloud; a lost part's cloud spreads.

    Both are smoothed, ``s <- (1 - flag_smoothing) s + flag_smoothing x`` (the same for
    ``y``). The first tracked frame (the init frame) is skipped; the next ``flag_warmup``
    frames set each part's reference levels ``Rx``, ``Ry`` (their means) and are never
    flagged. After that a part's score is

    ``z = (Rx - sx) / flag_confidence_drop + (sy - Ry) / flag_spread_rise``

    (how far its confidence fell below its own level, plus how far its spread rose above
    it, each in units of its setting). A part becomes flagged when ``z > 1`` and stays
    flagged until ``z < flag_leave`` (hysteresis). While a part is not flagged its references
    follow it slowly, ``R <- (1 - flag_adapt) R + flag_adapt x`` (and ``y``), so a slow
    change of view or lighting is not a loss; a flagged part's references stay put. A
    part on which every cue abstained (confidence 0) is always flagged and leaves the
    levels as they were.

    ``flag_confidence_drop = 2`` means a fall of the confidence to e^-2 (about a seventh)
    of the part's level alone flags it; ``flag_spread_rise = 0.6`` a spread grown to
    e^0.6 (1.8) times its level alone; half of each together do too.

:class:`LostFlag` keeps every person's and part's levels; :meth:`LostFlag.state` and
:meth:`LostFlag.restore` go into the tracker's checkpoint so that ``--resume`` reports the
same flags. :func:`relative_flags` is the same rule written as a plain loop over a whole
sequence.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["RULES", "LostFlag", "relative_flags", "part_spread_mm", "spread_points", "spreads"]

RULES = ("relative", "absolute")
#: Confidences are floored at this before the log (a part at 1e-5 reads as 1e-4).
CONF_FLOOR = 1e-4
#: The joints whose spread measures each part of the conventions (evaluation's part joints).
PART_SPREAD_JOINTS: dict[str, tuple[str, ...]] = {
    "torso": ("pelvis", "thorax", "head", "l_shoulder", "r_shoulder", "l_hip", "r_hip"),
    "l_arm": ("l_elbow", "l_wrist"),
    "r_arm": ("r_elbow", "r_wrist"),
    "l_leg": ("l_knee", "l_ankle"),
    "r_leg": ("r_knee", "r_ankle"),
}
_STATE_KEYS = ("flag_count", "flag_sx", "flag_sy", "flag_rx", "flag_ry", "flag_on")


def spread_points(layout) -> list[tuple[str, list[int]]]:
    """Per part of ``layout``: ``("joints", joint indices)`` for a part of the conventions,
    else ``("segments", its segment indices)``."""
    out = []
    for k, part in enumerate(layout.parts):
        names = PART_SPREAD_JOINTS.get(part)
        if names is not None and all(n in layout.joints for n in names):
            out.append(("joints", [layout.joints.index(n) for n in names]))
        else:
            out.append(("segments", [s for s, p in enumerate(layout.segment_part) if p == k]))
    return out


def part_spread_mm(points: np.ndarray, weights: np.ndarray) -> float:
    """Weighted RMS distance (mm) of points across particles from their weighted mean.

    Parameters
    ----------
    points : (N, M, 3) metres, M points of one part for N particles.
    weights : (N,) non-negative (normalised here; all zero or not finite: uniform).

    Returns
    -------
    sqrt(sum_n w_n sum_m |p_nm - mean_m|^2 / M) * 1000.
    """
    w = np.asarray(weights, float)
    s = w.sum()
    w = np.full(w.shape, 1.0 / w.size) if not np.isfinite(s) or s <= 0 else w / s
    mean = np.tensordot(w, points, axes=(0, 0))  # (M, 3)
    sq = np.square(points - mean[None]).sum(axis=-1).mean(axis=-1)  # (N,)
    return float(math.sqrt(max(float(w @ sq), 0.0)) * 1000.0)


def _settings(t: dict[str, Any]) -> tuple[int, float, float, float, float, float]:
    return (int(t["flag_warmup"]), float(t["flag_smoothing"]), float(t["flag_confidence_drop"]),
            float(t["flag_spread_rise"]), float(t["flag_leave"]), float(t["flag_adapt"]))


def relative_flags(confidence: np.ndarray, spread: np.ndarray, tracker_cfg: dict[str, Any]) -> np.ndarray:
    """The relative rule over a whole sequence, one part and frame at a time (a plain loop;
    the reference for :class:`LostFlag`).

    Parameters
    ----------
    confidence : (F, K) confidences of K parts over F tracked frames, the init frame first.
    spread : (F, K) their spreads in mm.
    tracker_cfg : the config's ``[tracker]`` table.

    Returns
    -------
    (F, K) bool, the flags.
    """
    W, a, dc, ds, leave, adapt = _settings(tracker_cfg)
    c = np.asarray(confidence, float)
    F, K = c.shape
    out = np.zeros((F, K), bool)
    for k in range(K):
        count, on = 0, False
        sx = sy = rx = ry = 0.0
        for f in range(F):
            if c[f, k] <= 0.0:
                out[f, k] = True
                continue
            count += 1
            if count == 1:  # the init frame: skipped
                continue
            x = math.log(max(c[f, k], CONF_FLOOR))
            y = math.log1p(spread[f, k])
            if count == 2:
                sx, sy = x, y
            else:
                sx, sy = (1 - a) * sx + a * x, (1 - a) * sy + a * y
            if count <= W + 1:
                rx += x / W
                ry += y / W
                continue
            z = (rx - sx) / dc + (sy - ry) / ds
            on = z > leave if on else z > 1.0
            out[f, k] = on
            if not on:
                rx, ry = (1 - adapt) * rx + adapt * x, (1 - adapt) * ry + adapt * y
    return out


class LostFlag:
    """Per person and part flags, frame by frame.

    Parameters
    ----------
    tracker_cfg : the config's ``[tracker]`` table (``flag_rule``, ``lost_fitness`` and the
        ``flag_*`` settings).
    shape : (people, parts).
    """

    def __init__(self, tracker_cfg: dict[str, Any], shape: tuple[int, int]) -> None:
        self.rule = str(tracker_cfg["flag_rule"])
        self.fitness = float(tracker_cfg["lost_fitness"])
        self.warmup, self.a, self.dc, self.ds, self.leave, self.adapt = _settings(tracker_cfg)
        self.count = np.zeros(shape, np.int64)  # frames seen (abstentions not counted)
        self.sx = np.zeros(shape)  # smoothed log confidence
        self.sy = np.zeros(shape)  # smoothed log(1 + spread)
        self.rx = np.zeros(shape)  # reference levels
        self.ry = np.zeros(shape)
        self.on = np.zeros(shape, bool)

    @property
    def needs_spread(self) -> bool:
        """Whether :meth:`update` reads the spread (the absolute rule does not)."""
        return self.rule == "relative"

    def update(self, confidence: np.ndarray, spread: np.ndarray | None = None) -> np.ndarray:
        """The flags (people, parts) of this frame from its ``confidence`` (people, parts)
        and ``spread`` (people, parts, mm; ignored by the absolute rule)."""
        c = np.asarray(confidence, float)
        if self.rule == "absolute":
            return c < self.fitness
        seen = c > 0.0
        x = np.log(np.maximum(c, CONF_FLOOR))
        y = np.log1p(np.asarray(spread, float))
        count = np.where(seen, self.count + 1, self.count)
        first = seen & (count == 2)
        later = seen & (count > 2)
        self.sx = np.where(first, x, np.where(later, (1 - self.a) * self.sx + self.a * x, self.sx))
        self.sy = np.where(first, y, np.where(later, (1 - self.a) * self.sy + self.a * y, self.sy))
        warm = seen & (count >= 2) & (count <= self.warmup + 1)
        self.rx = np.where(warm, self.rx + x / self.warmup, self.rx)
        self.ry = np.where(warm, self.ry + y / self.warmup, self.ry)
        judged = seen & (count > self.warmup + 1)
        z = (self.rx - self.sx) / self.dc + (self.sy - self.ry) / self.ds
        on = np.where(self.on, z > self.leave, z > 1.0)
        self.on = np.where(judged, on, self.on)
        follow = judged & ~self.on
        self.rx = np.where(follow, (1 - self.adapt) * self.rx + self.adapt * x, self.rx)
        self.ry = np.where(follow, (1 - self.adapt) * self.ry + self.adapt * y, self.ry)
        self.count = count
        return (judged & self.on) | ~seen

    def state(self) -> dict[str, np.ndarray]:
        """Arrays for the checkpoint."""
        return {"flag_count": self.count.copy(), "flag_sx": self.sx.copy(), "flag_sy": self.sy.copy(),
                "flag_rx": self.rx.copy(), "flag_ry": self.ry.copy(), "flag_on": self.on.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> bool:
        """Set from :meth:`state`'s arrays; returns False (and keeps fresh levels) when the
        checkpoint has none."""
        if not all(k in state for k in _STATE_KEYS):
            return False
        self.count = np.array(state["flag_count"], np.int64)
        self.sx, self.sy = np.array(state["flag_sx"], float), np.array(state["flag_sy"], float)
        self.rx, self.ry = np.array(state["flag_rx"], float), np.array(state["flag_ry"], float)
        self.on = np.array(state["flag_on"], bool)
        return True


def spreads(layout, sets: Sequence, joints_of, frames_of) -> np.ndarray:
    """(people, parts) spreads in mm of the particle sets after a frame.

    ``joints_of(person, params (N, P)) -> (N, J, 3)`` and ``frames_of(person, params) -> (R,
    t (N, S, 3))`` are the body models' (the tracker passes its checked plugin calls); the
    weights are the particles' carried fitness of the part (those of the estimate).
    """
    plan = spread_points(layout)
    out = np.zeros((len(sets), layout.n_parts))
    for p, s in enumerate(sets):
        J = joints_of(p, s.params) if any(kind == "joints" for kind, _ in plan) else None
        T = frames_of(p, s.params)[1] if any(kind == "segments" for kind, _ in plan) else None
        for k, (kind, idx) in enumerate(plan):
            pts = (J if kind == "joints" else T)[:, idx]
            out[p, k] = part_spread_mm(pts, s.fitness[:, k])
    return out
