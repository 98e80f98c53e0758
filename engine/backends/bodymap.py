"""The body-map word (``FrameInputs.body``), one source for the host, the NumPy reference and
the kernels (which get these as build options).

Per (person, pixel) a uint32: bits 0-2 the person's nearest own part at the pixel
(:data:`BODY_NONE` where none), bits 3-31 its camera depth in whole millimetres
(:data:`BODY_FAR` where none). Three bits keep at most 7 parts per body model.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BODY_PART_BITS", "BODY_NONE", "BODY_FAR", "BODY_EMPTY", "BODY_DEPTH_UNIT", "BODY_UNITS_PER_METRE", "build_options"]

BODY_PART_BITS = 3
BODY_NONE = (1 << BODY_PART_BITS) - 1
BODY_FAR = (1 << (32 - BODY_PART_BITS)) - 1
BODY_EMPTY = np.uint32(BODY_NONE | (BODY_FAR << BODY_PART_BITS))
#: Metres per depth unit of the word, and units per metre.
BODY_DEPTH_UNIT = 0.001
BODY_UNITS_PER_METRE = 1000.0


def build_options() -> tuple[str, ...]:
    """The kernels' ``-D`` options of the word layout."""
    return (f"-DSP_BODY_PART_BITS={BODY_PART_BITS}", f"-DSP_BODY_NONE={BODY_NONE}u",
            f"-DSP_BODY_DEPTH_UNIT={BODY_DEPTH_UNIT!r}f")
