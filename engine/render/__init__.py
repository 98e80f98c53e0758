"""Pictures of a tracked take: overlays of the tracked skeleton and model outline on the
footage, video writing, mosaics and crops that follow the people (``stratapose render``).

:func:`render_take` is what the command runs; :mod:`~stratapose.render.overlay` draws,
:mod:`~stratapose.render.views` places the footage, :mod:`~stratapose.render.video` encodes,
:mod:`~stratapose.render.tracked` reads ``poses.jsonl`` whole, :mod:`~stratapose.render.style`
holds the colours and the legend.
"""

from __future__ import annotations

__all__ = ["render_take"]


def __getattr__(name: str):
    if name == "render_take":
        from stratapose.render.take import render_take

        return render_take
    raise AttributeError(name)
