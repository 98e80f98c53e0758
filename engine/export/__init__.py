"""Exports of a tracker run for animation and biomechanics tools (``stratapose export``).

One module per format (:mod:`~stratapose.export.bvh`, :mod:`~stratapose.export.trc`,
:mod:`~stratapose.export.c3d`, :mod:`~stratapose.export.table` for CSV and NPZ), the run
read as arrays (:mod:`~stratapose.export.tracks`), the export frame
(:mod:`~stratapose.export.axes`), smoothing (:mod:`~stratapose.export.smooth`), the BVH
skeleton and its rotations (:mod:`~stratapose.export.skeleton`) and the driver
(:mod:`~stratapose.export.run`). docs/export.md describes every choice.
"""

from __future__ import annotations

__all__ = ["export_run", "FORMATS"]


def __getattr__(name: str):
    if name in __all__:
        from stratapose.export import run

        return getattr(run, name)
    raise AttributeError(name)
