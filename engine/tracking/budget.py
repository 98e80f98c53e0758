"""The adaptive particle budget: extra evaluations for the parts and the frames that need
them, at most a fixed number per frame (docs/recovery.md, "Adaptive budget").

The budget is the driver's (:func:`stratapose.tracking.sampling.sample_frame`): after a
layer's resampling, the parts of that layer that fell get an extra *pass*, as long as the
frame has passes left (``[budget] passes``, 0: off, the paper's one pass per layer).

Need (per person and part, at the part's weighting step of this frame)
    Its confidence (best fitness) is below ``floor``, or its log confidence is more than
    ``drop`` below its *level*: the smoothed log confidence of the earlier
    frames (a new frame weighs ``smoothing``; the first frame after the start sets it).
    A part on which every cue abstained (confidence 0) never needs one: no pass can help.

Pass (one batched evaluation of the layer, for every person sampled)
    Each particle of a part in need is moved by the dynamics' noise alone, times ``scale``
    (``Dynamics.perturb``: no drift, no state change), through the body model's constraint;
    the parts not in need keep their particles. The move is a Metropolis step per particle
    on the weighted fitness ``f ** tracker.weight_exponent``: it is taken when
    ``log f' - log f > log u``, u uniform, so every improvement is taken and a worse move
    sometimes. The step keeps each particle in its slot (the parts' pairing with the trunk
    the compromise chose stays), keeps the set's diversity (no resampling), and leaves the
    dynamics' state (velocities) as the frame's first pass set it. The target is the
    fitness, not the posterior: a local search of the parts that fell, as in annealed
    particle filtering, not a change of the filter.

    A part still in need after a pass (judged by the best fitness so far, its new
    evaluations included) gets the next pass while passes are left. Passes go first come,
    first served: the root layer (which the later layers ride on) before the limbs. The
    frame's confidence stays the weighting step's: the recovery (``lost_widen``, the
    searches) and the lost flag see the frame as without the passes.

With ``passes = 0`` nothing is evaluated and no random number drawn: a run is the same to
the bit as without the budget.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from stratapose.errors import InputError

__all__ = ["BudgetSettings", "Budget", "settings_from_config", "DEFAULTS"]


@dataclass(frozen=True)
class BudgetSettings:
    """The ``[budget]`` table (module docstring).

    Attributes
    ----------
    passes : at most this many extra passes per frame, over every layer and person (0: off).
    scale : the noise of a pass, times the dynamics' noise of a frame.
    floor : a part needs a pass when its confidence is below this (0: never by this rule) ...
    drop : ... or when its log confidence is this far below its level.
    smoothing : weight of a new frame in a part's level, in (0, 1].
    """

    passes: int = 0
    scale: float = 3.0
    floor: float = 0.0
    drop: float = 0.7
    smoothing: float = 0.2

    @property
    def active(self) -> bool:
        return self.passes > 0


DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(BudgetSettings)}


def settings_from_config(table: dict, source: str = "config") -> BudgetSettings:
    """The settings of a ``[budget]`` table.

    Raises
    ------
    InputError
        An unknown key or a value out of range, named with ``source``.
    """
    from stratapose.tracking.config import settings_table

    s = settings_table(BudgetSettings, table, "budget", source)
    problems = []
    if not (isinstance(s.passes, int) and not isinstance(s.passes, bool) and 0 <= s.passes <= 64):
        problems.append(f"{source}: budget.passes must be an integer in [0, 64] (0: off), got {s.passes!r}")

    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))

    if not (number(s.scale) and 0.0 < s.scale <= 10.0):
        problems.append(f"{source}: budget.scale must be a number in (0, 10], got {s.scale!r}")
    if not (number(s.floor) and 0.0 <= s.floor <= 1.0):
        problems.append(f"{source}: budget.floor must be a number in [0, 1] (a confidence), got {s.floor!r}")
    if not (number(s.drop) and s.drop > 0.0):
        problems.append(f"{source}: budget.drop must be a number > 0 (log confidence), got {s.drop!r}")
    if not (number(s.smoothing) and 0.0 < s.smoothing <= 1.0):
        problems.append(f"{source}: budget.smoothing must be a number in (0, 1], got {s.smoothing!r}")
    if problems:
        raise InputError("\n".join(problems))
    return s


class Budget:
    """The passes of one tracker: which parts need one, how many the frame has left, and each
    part's level (checkpointed: :meth:`state`, :meth:`restore`).

    Parameters
    ----------
    settings : the ``[budget]`` settings.
    shape : (people, parts) of the scene.
    """

    def __init__(self, settings: BudgetSettings, shape: tuple[int, int]) -> None:
        self.settings = settings
        self.level = np.full(shape, np.nan)  # smoothed log confidence; NaN before the first frame
        self.left = 0
        self.active: list[int] = list(range(shape[0]))
        #: Passes spent and part-passes (a part of a person in one pass) over the run.
        self.stats = {"passes": 0, "part_passes": 0, "frames": 0}

    @property
    def scale(self) -> float:
        """The noise of a pass, times the dynamics'."""
        return float(self.settings.scale)

    def begin_frame(self, active) -> None:
        """A new frame: ``passes`` passes left; ``active`` are the scene's person numbers of
        the driver's persons 0, 1, ... (the people sampled)."""
        self.left = int(self.settings.passes)
        self.active = [int(p) for p in active]

    def wanted(self, parts, confidence: np.ndarray) -> np.ndarray:
        """(people sampled, L) bool: the parts of the layer ``parts`` that need a pass now
        (all False when the frame has no pass left).

        Parameters
        ----------
        parts : the layer's part indices (L,).
        confidence : (people sampled, L) their confidence so far this frame.
        """
        conf = np.asarray(confidence, float)
        if self.left <= 0:
            return np.zeros(conf.shape, bool)
        level = self.level[np.ix_(self.active, list(parts))]
        with np.errstate(divide="ignore"):
            log_c = np.log(conf)
        fell = np.isfinite(level) & (log_c < level - float(self.settings.drop))
        return (conf > 0.0) & ((conf < float(self.settings.floor)) | fell)

    def spend(self, need: np.ndarray) -> None:
        """Book one pass for the parts ``need`` (people sampled, L)."""
        if self.left == int(self.settings.passes):  # the frame's first
            self.stats["frames"] += 1
        self.left -= 1
        self.stats["passes"] += 1
        self.stats["part_passes"] += int(np.count_nonzero(need))

    def update(self, confidence: np.ndarray, present: np.ndarray) -> None:
        """After the frame: each present person's parts' levels follow their confidence
        (people, parts); a part with confidence 0 (every cue abstained) keeps its level."""
        conf = np.asarray(confidence, float)
        a = float(self.settings.smoothing)
        with np.errstate(divide="ignore"):
            log_c = np.log(conf)
        ok = np.asarray(present, bool)[:, None] & (conf > 0.0)
        smoothed = np.where(np.isfinite(self.level), (1.0 - a) * self.level + a * log_c, log_c)
        self.level = np.where(ok, smoothed, self.level)

    def state(self) -> dict[str, np.ndarray]:
        return {"budget_level": self.level.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        if "budget_level" not in state:
            raise InputError("checkpoint: it has no state of the adaptive budget ([budget] passes was 0 when it "
                             "was written); track again with --force or with the same config")
        self.level = np.array(state["budget_level"], float)
