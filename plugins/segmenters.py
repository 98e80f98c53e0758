"""The built-in segmenters ``chroma``, ``background`` and ``median``, a built-in plugin.

Their methods: :mod:`stratapose.scene.segmentation.chroma` and
:mod:`stratapose.scene.segmentation.background`; the classes:
:mod:`stratapose.scene.segmentation.segmenters`.
"""

from __future__ import annotations

from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.records import SegmenterRecord
from stratapose.scene.segmentation.segmenters import make_background, make_chroma, make_median

__all__ = ["BUILTIN_RECORDS"]

BUILTIN_RECORDS = (
    SegmenterRecord(name="chroma", factory=make_chroma,
                    description="chroma key against a blue or green screen (thresholds from the image border)"),
    SegmenterRecord(name="background", factory=make_background,
                    description="difference to clean plates backgrounds/<camera>.<suffix>, shadows and gain allowed"),
    SegmenterRecord(name="median", factory=make_median,
                    description="difference to the per-pixel median of frames sampled over the take"),
)


@hookimpl
def stratapose_register_segmenters() -> list[SegmenterRecord]:
    return list(BUILTIN_RECORDS)
