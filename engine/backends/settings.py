"""Settings of the cue evaluation (method notes, Cues; Several people)."""

from __future__ import annotations

from dataclasses import dataclass

from stratapose.errors import InputError

#: Cue names, as the tracker config spells them.
CUES = ("overlap", "edge", "edge-dt", "colour")

#: Colour readings: the corrected conditions (default) and the conditions as printed.
COLOUR_READINGS = ("corrected", "printed")


@dataclass(frozen=True)
class CueSettings:
    """Thresholds of the cues.

    Attributes
    ----------
    k_contour
        Overlap skips, per camera, points with ``|n . v| < k_contour`` (0.2).
    t_max
        Edge distance cap in metres (0.05); ``C_e = mean(min(|t|, t_max)) / t_max``.
    occlusion_margin
        Colour and edge samples deeper than the occluder depth map by more than this (metres)
        are skipped (0.03).
    colour_reading
        ``"corrected"`` (stratapose's reading, the default) or ``"printed"``.
    k_black, k_colour, k_saturation
        Value, saturation and saturation-difference thresholds in [0, 1]. The paper gives no
        values; these defaults are stratapose's choice.
    k_hue
        Hue threshold in degrees (circular distance).
    """

    k_contour: float = 0.2
    t_max: float = 0.05
    occlusion_margin: float = 0.03
    colour_reading: str = "corrected"
    k_black: float = 0.15
    k_colour: float = 0.25
    k_hue: float = 25.0
    k_saturation: float = 0.3

    def __post_init__(self) -> None:
        if self.colour_reading not in COLOUR_READINGS:
            raise InputError(f"colour_reading: expected one of {COLOUR_READINGS}, got {self.colour_reading!r}")
        if not self.t_max > 0:
            raise InputError(f"t_max: expected a positive distance in metres, got {self.t_max}")
        if not 0 <= self.k_contour < 1:
            raise InputError(f"k_contour: expected a value in [0, 1), got {self.k_contour}")
        if not self.occlusion_margin >= 0:
            raise InputError(f"occlusion_margin: expected >= 0 metres, got {self.occlusion_margin}")

    @property
    def printed(self) -> bool:
        """True for the printed colour reading."""
        return self.colour_reading == "printed"


def check_cues(cues: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """Validate cue names; return them as a tuple (``edge`` and ``edge-dt`` exclude each other)."""
    cues = tuple(cues)
    for cue in cues:
        if cue not in CUES:
            raise InputError(f"cues: unknown cue {cue!r}, expected some of {CUES}")
    if len(set(cues)) != len(cues):
        raise InputError(f"cues: a cue is named twice in {list(cues)}")
    return cues
