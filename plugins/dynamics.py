"""The paper's dynamics (``paper``), a built-in plugin.

Method notes, Dynamics, applied to each parameter group of the body model's layout by its
kind (``stratapose.body.layout.GROUP_KINDS``):

- ``translation`` (the torso centre): a 3D Gaussian, plus a damped constant velocity
  (stratapose's addition; ``torso_velocity_damping = 0`` is the paper's pure Gaussian);
- ``rotation``: ``R' = R exp([w]x)`` with ``w ~ N(0, diag(sigma^2))`` in the part's own axes
  (the torso about its centre: the parameters' position *is* that centre; another part, such
  as neck-25's head, about its joint);
- ``position`` (a hand or foot in the torso frame): ``x' = x + v + noise`` (3D Gaussian),
  with ``v`` the damped velocity of the last frame;
- ``angle`` (a swivel): plus a 1D Gaussian; elbows and knees follow by the model's IK.

Every standard deviation is a setting per part (metres or radians per frame at 25 fps,
scaled by ``25 / fps``). The per-part ``scale`` widens a part's noise (the tracker widens a
lost part's). State: one velocity per translation and position group
(``velocity:<group name>``), owned by the group's part.

Fast motion (stratapose's additions, on hands and feet, the ``position`` groups):

- ``adaptive_noise`` k (per part; default 0, off; 1 on the feet helps a fast walk): the noise sd per
  axis of a part becomes ``max(sd, k |v_mean|)``, ``v_mean`` the mean velocity (metres per
  frame) of that person's particles of the part -- the part's recent motion as the filter
  saw it. A foot that swung 10 cm last frame spreads its hypotheses about 7 cm (damping 0.7)
  instead of 3 cm; a part at rest or moving slowly keeps ``sd`` exactly, so slow motion is
  not made noisier. The mean over particles, not each particle's own velocity, because a
  particle's velocity is mostly its own last noise draw (standing still, a particle's
  ``|v|`` is typically 2-3 cm per frame, the mean's under 1 cm).
- ``still_fraction`` f (per part; default 0): each particle's hand or foot drops its
  velocity with probability f this frame (a constant-position hypothesis beside the
  constant-velocity one), for a sudden stop or reversal.

Both are per frame whatever the frame rate (``v`` is per frame, ``sd`` scaled by
``25 / fps``), and the per-part ``scale`` multiplies the adapted sd. Why it is off by default
and what was measured: docs/motion.md, *Dynamics for fast motion*.

With ``adaptive_noise = 0`` and ``still_fraction = 0`` the model and its random numbers are
exactly those of the plain model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stratapose.body.layout import PAPER22_LAYOUT, BodyLayout, ParamGroup
from stratapose.errors import InputError
from stratapose.geometry.rotation import matrix_to_rotvec, rotvec_to_matrix
from stratapose.plugin.context import DynamicsContext
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.protocols import StateSpec
from stratapose.plugin.records import DynamicsRecord

__all__ = ["PaperDynamics", "make_paper_dynamics", "LIMB_DEFAULT_SD", "ADAPTIVE_DEFAULT", "STILL_DEFAULT"]

LIMB_DEFAULT_SD = {"l_arm": 0.03, "r_arm": 0.03, "l_leg": 0.03, "r_leg": 0.03}
#: ``adaptive_noise`` per part with a position group (0 for a part not listed).
ADAPTIVE_DEFAULT = {"l_arm": 0.0, "r_arm": 0.0, "l_leg": 0.0, "r_leg": 0.0}
#: ``still_fraction`` per part with a position group (0 for a part not listed).
STILL_DEFAULT = {"l_arm": 0.0, "r_arm": 0.0, "l_leg": 0.0, "r_leg": 0.0}
#: Rotation noise of a part other than the root (radians per frame at 25 fps).
PART_ROTATION_DEFAULT_SD = 0.08
_KNOWN = ("torso_translation_sd", "torso_rotation_sd", "limb_sd", "rotation_sd", "swivel_sd", "velocity_damping",
          "torso_velocity_damping", "adaptive_noise", "still_fraction")


def _number(key: str, v: Any, lo: float = 0.0, hi: float | None = None) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v >= lo
    if not ok or (hi is not None and v > hi):
        want = f"a number in [{lo}, {hi}]" if hi is not None else f"a number >= {lo}"
        raise InputError(f"[dynamics.paper] {key}: expected {want}, got {v!r}")
    return float(v)


@dataclass
class PaperDynamics:
    """Gaussian torso dynamics and constant-velocity limb dynamics in the torso frame.

    Parameters (settings, per frame at 25 fps)
    ------------------------------------------
    torso_translation_sd : float
        Per axis, metres (0.015).
    torso_rotation_sd : float
        Per torso axis, radians (0.06).
    limb_sd : dict
        Per part with a position group (a hand or foot), metres per axis (0.03).
    rotation_sd : dict
        Per part other than the torso with a rotation group (e.g. neck-25's ``head``),
        radians per axis (0.08).
    swivel_sd : float
        Radians (0.15).
    velocity_damping : float
        The position velocity kept from frame to frame, in [0, 1] (0.7); 0 turns the
        constant-velocity term off.
    torso_velocity_damping : float
        The same for the torso centre (0.8; ``--preset paper`` gives 0, the paper's pure
        Gaussian).
    adaptive_noise : float or dict
        Per part with a position group, the gain k of ``max(sd, k |v_mean|)`` (see the module
        docstring); a number sets every such part, a table the parts it names (the others
        keep :data:`ADAPTIVE_DEFAULT`: 0).
    still_fraction : float or dict
        In [0, 1], per part with a position group: the share of particles whose hand or foot
        drops its velocity each frame; a number or a table as ``adaptive_noise`` (the others
        keep :data:`STILL_DEFAULT`, 0).
    fps : float
        The scene's frame rate.
    layout : BodyLayout
        The body model's layout (paper-22's by default).
    """

    torso_translation_sd: float = 0.015
    torso_rotation_sd: float = 0.06
    limb_sd: dict[str, float] = field(default_factory=dict)
    rotation_sd: dict[str, float] = field(default_factory=dict)
    swivel_sd: float = 0.15
    velocity_damping: float = 0.7
    torso_velocity_damping: float = 0.8
    adaptive_noise: float | dict[str, float] = field(default_factory=dict)
    still_fraction: float | dict[str, float] = field(default_factory=dict)
    fps: float = 25.0
    layout: BodyLayout = PAPER22_LAYOUT
    name: str = "paper"

    def __post_init__(self) -> None:
        for key in ("torso_translation_sd", "torso_rotation_sd", "swivel_sd"):
            setattr(self, key, _number(key, getattr(self, key)))
        for key in ("velocity_damping", "torso_velocity_damping"):
            setattr(self, key, _number(key, getattr(self, key), 0.0, 1.0))
        if not (isinstance(self.fps, (int, float)) and self.fps > 0):
            raise InputError(f"[dynamics.paper]: fps must be > 0, got {self.fps}")
        L = self.layout
        pos_parts = [L.parts[g.part] for g in L.groups if g.kind == "position"]
        rot_parts = [L.parts[g.part] for g in L.groups if g.kind == "rotation" and g.part not in L.layers[0]]
        for key, table, parts, default in (("limb_sd", self.limb_sd, pos_parts, 0.03),
                                           ("rotation_sd", self.rotation_sd, rot_parts, PART_ROTATION_DEFAULT_SD)):
            if not isinstance(table, dict):
                raise InputError(f"[dynamics.paper] {key}: expected a table of part = number, got {table!r}")
            unknown = set(table) - set(parts)
            if unknown:
                raise InputError(f"[dynamics.paper] {key}: unknown parts {sorted(unknown)} for body model "
                                 f"{L.name!r}; expected some of {parts}")
            full = {p: float(LIMB_DEFAULT_SD.get(p, default)) if key == "limb_sd" else default for p in parts}
            full.update({p: _number(f"{key}.{p}", v) for p, v in table.items()})
            setattr(self, key, full)
        self.adaptive_noise = self._part_table("adaptive_noise", self.adaptive_noise, pos_parts, ADAPTIVE_DEFAULT)
        self.still_fraction = self._part_table("still_fraction", self.still_fraction, pos_parts, STILL_DEFAULT, 1.0)

    def _part_table(self, key: str, value: Any, parts: list[str], defaults: dict[str, float],
                    hi: float | None = None) -> dict[str, float]:
        """A number (every part) or a table of part = number (the others keep ``defaults``)
        as {part: value} over ``parts``, each in [0, hi]."""
        if isinstance(value, dict):
            unknown = set(value) - set(parts)
            if unknown:
                raise InputError(f"[dynamics.paper] {key}: unknown parts {sorted(unknown)} for body model "
                                 f"{self.layout.name!r}; expected some of {parts}")
            full = {p: float(defaults.get(p, 0.0)) for p in parts}
            full.update({p: _number(f"{key}.{p}", v, 0.0, hi) for p, v in value.items()})
            return full
        try:
            x = _number(key, value, 0.0, hi)
        except InputError:
            want = f"a number in [0, {hi:g}]" if hi is not None else "a number >= 0"
            raise InputError(f"[dynamics.paper] {key}: expected {want} or a table of part = number, "
                             f"got {value!r}") from None
        return {p: x for p in parts}

    @property
    def _time_scale(self) -> float:
        return 25.0 / float(self.fps)

    def state_spec(self) -> list[StateSpec]:
        """One velocity (3,) per translation and position group."""
        return [StateSpec(f"velocity:{g.name}", self.layout.parts[g.part], (3,))
                for g in self.layout.groups if g.kind in ("translation", "position")]

    def _sd(self, g: ParamGroup) -> float:
        part = self.layout.parts[g.part]
        if g.kind == "translation":
            return self.torso_translation_sd
        if g.kind == "rotation":
            return self.torso_rotation_sd if g.part in self.layout.layers[0] else self.rotation_sd[part]
        if g.kind == "position":
            return self.limb_sd[part]
        return self.swivel_sd

    def propagate(self, layer: int, params: np.ndarray, state: Mapping[str, np.ndarray],
                  rng: np.random.Generator, scale: np.ndarray) -> np.ndarray:
        """New (N, P) parameters with the layer's parts moved; the others untouched.

        Parameters
        ----------
        layer : index into the layout's layers.
        params : (N, P).
        state : ``velocity:<group>`` -> (N, 3).
        scale : (N, L) multiplies each part's standard deviations, per particle.
        """
        return self._move(layer, params, state, rng, scale)

    def _move(self, layer: int, params: np.ndarray, state: Mapping[str, np.ndarray] | None,
              rng: np.random.Generator, scale: np.ndarray) -> np.ndarray:
        """:meth:`propagate` (``state`` given) or :meth:`perturb` (``state`` None: noise only)."""
        n = params.shape[0]
        out = params.copy()
        ts = self._time_scale
        parts = list(self.layout.layers[layer])
        for k, part in enumerate(parts):
            sc = np.broadcast_to(np.asarray(scale, float), (n, len(parts)))[:, k]
            for g in self.layout.part_groups(part):
                i0 = g.index[0]
                sd = self._sd(g)
                if g.kind == "translation":
                    sl = slice(i0, i0 + 3)
                    s = (sc * ts)[:, None]
                    if state is not None:
                        out[:, sl] += state[f"velocity:{g.name}"]
                    out[:, sl] += rng.standard_normal((n, 3)) * (sd * s)
                elif g.kind == "rotation":
                    sl = slice(i0, i0 + 3)
                    s = (sc * ts)[:, None]
                    w = rng.standard_normal((n, 3)) * (sd * s)
                    out[:, sl] = matrix_to_rotvec(rotvec_to_matrix(params[:, sl]) @ rotvec_to_matrix(w))
                elif g.kind == "position":
                    sl = slice(i0, i0 + 3)
                    if state is None:
                        out[:, sl] += rng.standard_normal((n, 3)) * (sd * ts * sc[:, None])
                        continue
                    name = self.layout.parts[part]
                    out[:, sl] += self._limb_step(state[f"velocity:{g.name}"], sd * ts, sc,
                                                  self.adaptive_noise[name], self.still_fraction[name], rng)
                else:
                    out[:, i0] += rng.standard_normal(n) * (sd * ts * sc)
        return out

    def perturb(self, layer: int, params: np.ndarray, rng: np.random.Generator, scale: np.ndarray) -> np.ndarray:
        """The layer's parts moved by the noise of one frame alone, times ``scale`` (N, L): no
        velocity, no still share, no adaptive noise (the adaptive budget's move,
        ``stratapose.tracking.budget``)."""
        return self._move(layer, params, None, rng, scale)

    @staticmethod
    def _limb_step(v: np.ndarray, sd: float, sc: np.ndarray, k_adapt: float, still: float,
                   rng: np.random.Generator) -> np.ndarray:
        """A hand's or foot's displacement (N, 3) with the adaptive noise and the still share.

        Parameters
        ----------
        v : (N, 3) the particles' velocities of the part (metres per frame).
        sd : the part's noise sd per axis at the scene's frame rate.
        sc : (N,) the per-particle scale of the part.
        k_adapt : the part's ``adaptive_noise`` gain.
        still : the part's ``still_fraction``.
        rng : the run's generator: first N uniforms when ``still > 0``, then (N, 3) normals,
            as the plain model.
        """
        n = v.shape[0]
        step = v
        if still > 0.0:
            keep = rng.random(n) >= still
            step = v * keep[:, None]
        sd_part = max(sd, k_adapt * float(np.linalg.norm(v.mean(axis=0)))) if n and k_adapt > 0.0 else sd
        return step + rng.standard_normal((n, 3)) * (sd_part * sc[:, None])

    def update_state(self, layer: int, before: np.ndarray, after: np.ndarray,
                     state: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The layer's velocities (N, 3): damping times (after - before) of each group."""
        out = {}
        for part in self.layout.layers[layer]:
            for g in self.layout.part_groups(part):
                if g.kind in ("translation", "position"):
                    sl = slice(g.index[0], g.index[0] + 3)
                    damping = self.torso_velocity_damping if g.kind == "translation" else self.velocity_damping
                    out[f"velocity:{g.name}"] = damping * (after[:, sl] - before[:, sl])
        return out


def make_paper_dynamics(settings: dict[str, Any] | None = None,
                        context: DynamicsContext | None = None) -> PaperDynamics:
    """Factory of the ``paper`` dynamics from its ``[dynamics.paper]`` settings."""
    settings = dict(settings or {})
    unknown = set(settings) - set(_KNOWN)
    if unknown:
        raise InputError(f"[dynamics.paper]: unknown keys {sorted(unknown)}; expected some of {sorted(_KNOWN)}")
    if context is None:
        return PaperDynamics(**settings)
    return PaperDynamics(**settings, fps=context.fps, layout=context.layout)


@hookimpl
def stratapose_register_dynamics():
    return [DynamicsRecord(
        name="paper", factory=make_paper_dynamics,
        description="Gaussian torso (exp-map rotation about the centre), constant-velocity limbs in the torso frame",
    )]
