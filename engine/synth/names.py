"""The names of the procedural motions, in one place (light to import: the command line reads
them before anything renders).

The motions themselves: :mod:`stratapose.synth.procedural`;
:func:`stratapose.synth.motions.make_motion` dispatches on these names.
"""

from __future__ import annotations

__all__ = ["MOTIONS", "default_motion"]

#: the procedural motions, in the order of :data:`stratapose.synth.motions.PROCEDURAL`
MOTIONS = ("walk", "wave", "bump")


def default_motion(people: int) -> str:
    """The procedural motion of a take with ``people`` people (benchmarks, fixtures): ``walk``
    for one person, ``bump`` for two."""
    return "bump" if people == 2 else "walk"
