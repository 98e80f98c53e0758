"""The tracker configuration (``tracker.toml``): schema, defaults, presets.

Every key is optional; unknown keys are errors naming the file and the key.
The whole schema with its defaults is :data:`DEFAULTS` (also documented in the
README)::

    [tracker]
    particles = 500               # per person
    cues = ["overlap", "edge-dt", "colour"]
    dynamics = "paper"
    body_model = "paper-22"
    resampler = "systematic"      # systematic | multinomial | residual
    compromise = "max"            # max | product | mean (method notes, step 5)
    weight_exponent = 3.0625      # particles are weighted by fitness ** this (paper: 1); with
                                  # beta 2 that samples like beta 3.5 while the confidence
                                  # (the fitness, beta 2) stays readable against lost_fitness
    lost_fitness = 0.1            # recovery trigger: a part whose best fitness is below this
    lost_widen = 3.0              # for lost_patience frames in a row has lost_fraction of its
    lost_patience = 3             # particles propagated with lost_widen times the dynamics
    lost_fraction = 0.25          # noise until it is found again
    reacquire_patience = 5        # a person whose torso stays below lost_fitness this many
                                  # frames in a row is searched for again in the visual hull
                                  # of the frame, and reported absent when no free blob of the
                                  # hull fits them (stratapose.tracking.reacquire); 0: never
    limb_search_patience = 0      # a limb below lost_fitness this many frames in a row is
                                  # searched for again on the frame, the torso held
                                  # (stratapose.tracking.limb_search); 0: never
    limb_search_margin = 3.0      # ... and taken where its summed log confidence over 3
                                  # samplings of the frame beats the current limb's by this
    flag_rule = "relative"        # the reported lost flag (stratapose.tracking.lost); paper:
                                  # "absolute" (confidence below lost_fitness)
    flag_warmup = 5               # frames after the init frame that set each part's levels
    flag_smoothing = 0.3          # weight of a new frame in the smoothed signals
    flag_confidence_drop = 2.0    # a fall of log confidence by this below the part's level ...
    flag_spread_rise = 0.6        # ... or a rise of log(1 + spread mm) by this (or a mix) flags
    flag_leave = 0.3              # a flagged part is cleared when its score is below this
    flag_adapt = 0.05             # an unflagged part's levels follow it at this rate
    occlusion = true              # occluder depth maps from the other people
    self_occlusion = false        # body maps: skip samples hidden by the person's own parts
    occlusion_margin = 0.03       # metres
    strict_plugins = false        # a broken third-party plugin is fatal

    [weights]                     # lambda per cue (edge and edge-dt share "edge"; a
                                  # third-party cue's weight is under its name, default 1)
    overlap = 0.5
    edge = 1.0
    colour = 0.5

    [beta]                        # per part, in the fitness exp(-(beta C)^2); a part of the
    torso = 2.0                   # body model without its own key takes "default" (2.0)
    ...

    [proposals]                   # limb proposals from the images (stratapose.tracking.proposals)
    fraction = 0.0                # share of a limb's particles drawn from the silhouettes (0: off)
    trigger = "always"            # always | lost (parts below lost_fitness at the last frame) |
                                  # flagged (parts the lost flag flagged at the last frame)
    jump = 0.02                   # the prior's chance of a jump while the part is tracked ...
    jump_lost = 0.3               # ... and while it is lost
    uniform = 0.2                 # share of those draws made uniform within the limb's reach
    samples = 1024                # points tried in the reach ball per part and frame
    spread = 0.04                 # metres about a candidate point
    torso_clearance = 0.12        # metres: candidates this near the torso's axis are dropped
    other_clearance = 0.25        # metres: ... and this near another person's
    limb_clearance = 0.08         # metres: ... and this near the person's other limbs not lost
    min_candidates = 4            # fewer: the draws are all uniform in the reach ball

    [budget]                      # the adaptive particle budget (stratapose.tracking.budget)
    passes = 0                    # at most this many extra passes per frame for the parts that
                                  # fell (0: off)
    scale = 3.0                   # the noise of a pass, times the dynamics'
    floor = 0.0                   # a part falls when its confidence is below this (0: never) or
    drop = 0.7                    # its log confidence this far below its smoothed level
    smoothing = 0.2               # weight of a new frame in that level

    [body_model.<name>]           # settings passed to that body model's factory

    [cue.<name>]                  # settings passed to that cue's factory

    [dynamics.<name>]             # settings passed to that dynamics model
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from stratapose.errors import InputError

DEFAULTS: dict[str, Any] = {
    "tracker": {
        "particles": 500,
        "cues": ["overlap", "edge-dt", "colour"],
        "dynamics": "paper",
        "body_model": "paper-22",
        "resampler": "systematic",
        "compromise": "max",
        "weight_exponent": 3.0625,
        "lost_fitness": 0.1,
        "lost_widen": 3.0,
        "lost_patience": 3,
        "lost_fraction": 0.25,
        "reacquire_patience": 5,
        "limb_search_patience": 0,
        "limb_search_margin": 3.0,
        "flag_rule": "relative",
        "flag_warmup": 5,
        "flag_smoothing": 0.3,
        "flag_confidence_drop": 2.0,
        "flag_spread_rise": 0.6,
        "flag_leave": 0.3,
        "flag_adapt": 0.05,
        "occlusion": True,
        "self_occlusion": False,
        "occlusion_margin": 0.03,
        "strict_plugins": False,
    },
    "weights": {"overlap": 0.5, "edge": 1.0, "colour": 0.5},
    "beta": {"torso": 2.0, "l_arm": 2.0, "r_arm": 2.0, "l_leg": 2.0, "r_leg": 2.0, "default": 2.0},
    "proposals": {"fraction": 0.0, "trigger": "always", "jump": 0.02, "jump_lost": 0.3, "uniform": 0.2,
                  "samples": 1024, "spread": 0.04, "torso_clearance": 0.12, "other_clearance": 0.25,
                  "limb_clearance": 0.08, "min_candidates": 4},
    "budget": {"passes": 0, "scale": 3.0, "floor": 0.0, "drop": 0.7, "smoothing": 0.2},
    "cue": {},
    "dynamics": {},
    "body_model": {},
}

PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {"tracker": {"cues": ["overlap", "edge", "colour"], "occlusion": False, "weight_exponent": 1.0,
                          "flag_rule": "absolute", "reacquire_patience": 0},
              "beta": {"torso": 3.5, "l_arm": 3.5, "r_arm": 3.5, "l_leg": 3.5, "r_leg": 3.5, "default": 3.5},
              "dynamics": {"paper": {"torso_velocity_damping": 0.0, "torso_translation_sd": 0.04,
                                     "adaptive_noise": 0.0}}},
}

_CHOICES = {
    "resampler": ("systematic", "multinomial", "residual"),
    "compromise": ("max", "product", "mean"),
    "flag_rule": ("relative", "absolute"),
}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _type_ok(value: Any, default: Any) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, (int, float)):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, list):
        return isinstance(value, list) and all(isinstance(x, str) for x in value)
    return isinstance(value, type(default))


def validate(cfg: dict[str, Any], source: str = "config") -> dict[str, Any]:
    """Check a user config against the schema; return it merged over the defaults.

    Raises
    ------
    InputError
        Listing every unknown key, wrong type or bad value, each with ``source``.
    """
    problems: list[str] = []
    for section, value in cfg.items():
        if section not in DEFAULTS:
            problems.append(f"{source}: unknown section [{section}] (expected one of {sorted(DEFAULTS)})")
            continue
        if not isinstance(value, dict):
            problems.append(f"{source}: [{section}] must be a table")
            continue
        if section in ("cue", "dynamics", "body_model"):
            for name, sub in value.items():
                if not isinstance(sub, dict):
                    problems.append(f"{source}: [{section}.{name}] must be a table")
            continue
        for key, v in value.items():
            if section in ("weights", "beta") and key not in DEFAULTS[section]:
                # third-party cues get a weight under their own name, other body models' parts a beta
                if not _type_ok(v, 1.0):
                    problems.append(f"{source}: {section}.{key} must be a number, got {v!r}")
                continue
            if key not in DEFAULTS[section]:
                problems.append(f"{source}: unknown key {section}.{key} (expected one of {sorted(DEFAULTS[section])})")
            elif not _type_ok(v, DEFAULTS[section][key]):
                problems.append(
                    f"{source}: {section}.{key} must be {type(DEFAULTS[section][key]).__name__}, got {v!r}"
                )
    merged = _merge(DEFAULTS, cfg) if not problems else {}
    if merged:
        t = merged["tracker"]
        for key, choices in _CHOICES.items():
            if t[key] not in choices:
                problems.append(f"{source}: tracker.{key} must be one of {list(choices)}, got {t[key]!r}")
        if not (isinstance(t["particles"], int) and t["particles"] >= 2):
            problems.append(f"{source}: tracker.particles must be an integer >= 2, got {t['particles']!r}")
        if not t["cues"]:
            problems.append(f"{source}: tracker.cues must name at least one cue")
        if not 0.0 <= t["lost_fitness"] <= 1.0:
            problems.append(f"{source}: tracker.lost_fitness must be in [0, 1], got {t['lost_fitness']}")
        if not (isinstance(t["lost_patience"], int) and t["lost_patience"] >= 1):
            problems.append(f"{source}: tracker.lost_patience must be an integer >= 1, got {t['lost_patience']!r}")
        if not (isinstance(t["limb_search_patience"], int) and t["limb_search_patience"] >= 0):
            problems.append(f"{source}: tracker.limb_search_patience must be an integer >= 0 (0: no limb "
                            f"re-search), got {t['limb_search_patience']!r}")
        if not t["limb_search_margin"] >= 0:
            problems.append(f"{source}: tracker.limb_search_margin must be >= 0, got {t['limb_search_margin']}")
        if not (isinstance(t["reacquire_patience"], int) and t["reacquire_patience"] >= 0):
            problems.append(f"{source}: tracker.reacquire_patience must be an integer >= 0 (0: no "
                            f"re-acquisition), got {t['reacquire_patience']!r}")
        if not 0 <= t["lost_fraction"] <= 1:
            problems.append(f"{source}: tracker.lost_fraction must be in [0, 1], got {t['lost_fraction']}")
        if t["lost_widen"] < 1:
            problems.append(f"{source}: tracker.lost_widen must be >= 1, got {t['lost_widen']}")
        if not (isinstance(t["flag_warmup"], int) and t["flag_warmup"] >= 1):
            problems.append(f"{source}: tracker.flag_warmup must be an integer >= 1, got {t['flag_warmup']!r}")
        if not 0 < t["flag_smoothing"] <= 1:
            problems.append(f"{source}: tracker.flag_smoothing must be in (0, 1], got {t['flag_smoothing']}")
        for key in ("flag_confidence_drop", "flag_spread_rise"):
            if not t[key] > 0:
                problems.append(f"{source}: tracker.{key} must be > 0 (a large value turns its signal off), "
                                f"got {t[key]}")
        if not 0 <= t["flag_leave"] <= 1:
            problems.append(f"{source}: tracker.flag_leave must be in [0, 1], got {t['flag_leave']}")
        if not 0 <= t["flag_adapt"] <= 1:
            problems.append(f"{source}: tracker.flag_adapt must be in [0, 1], got {t['flag_adapt']}")
        if not 0 < t["weight_exponent"] <= 100:
            problems.append(f"{source}: tracker.weight_exponent must be in (0, 100], got {t['weight_exponent']}")
        if t["occlusion_margin"] < 0:
            problems.append(f"{source}: tracker.occlusion_margin must be >= 0")
        for part, b in merged["beta"].items():
            if b <= 0:
                problems.append(f"{source}: beta.{part} must be > 0, got {b}")
        for cue, lam in merged["weights"].items():
            if lam < 0:
                problems.append(f"{source}: weights.{cue} must be >= 0, got {lam}")
        from stratapose.tracking.proposals import settings_from_config

        try:
            settings_from_config(merged["proposals"], source)
        except InputError as exc:
            problems.append(str(exc))
        from stratapose.tracking.budget import settings_from_config as budget_settings

        try:
            budget_settings(merged["budget"], source)
        except InputError as exc:
            problems.append(str(exc))
    if problems:
        raise InputError("\n".join(problems))
    return merged


def settings_table(cls, table: dict, section: str, source: str = "config"):
    """A settings dataclass ``cls`` from the config table ``[section]``.

    Raises
    ------
    InputError
        A key that is not a field of ``cls``, named with ``source`` and the section.
    """
    known = sorted(f.name for f in fields(cls))
    unknown = set(table) - set(known)
    if unknown:
        raise InputError(f"{source}: unknown key(s) {sorted(section + '.' + k for k in unknown)} (expected one of "
                         f"{known})")
    return cls(**table)


def load_config(path: str | Path | None = None, preset: str = "default") -> dict[str, Any]:
    """The effective config: defaults, then the preset, then the file.

    Parameters
    ----------
    path
        A ``tracker.toml``; None for defaults only.
    preset
        ``"default"`` or ``"paper"`` (the paper's cues, occlusion and self-occlusion off).
    """
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}: expected one of {sorted(PRESETS)}")
    cfg = copy.deepcopy(PRESETS[preset])
    source = "preset " + preset
    if path is not None:
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                user = tomllib.load(fh)
        except FileNotFoundError:
            raise InputError(f"{path}: config file not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{path}: not valid TOML: {exc}") from None
        validate(user, str(path))
        cfg = _merge(cfg, user)
        source = str(path)
    return validate(cfg, source)
