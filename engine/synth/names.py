"""The names of the procedural motions, in one place (light to import: the command line reads
them before anything renders).

The motions themselves: :mod:`stratapose.synth.procedural`;
:func:`stratapose.synth.motions.make_motion` dispatches on these names.
"""

from __future__ import annotations

__all__ = ["MOTIONS", "MAX_PEOPLE", "default_motion", "split_motion"]

#: the procedural motions, in the order of :data:`stratapose.synth.motions.PROCEDURAL`
MOTIONS = ("walk", "wave", "bump", "exit")
#: the most people a synthetic take holds (ids alice, bob, carol, dave; one clothing palette each)
MAX_PEOPLE = 4


def default_motion(people: int) -> str:
    """The procedural motion of a take with ``people`` people (benchmarks, fixtures): ``walk``
    for one person, ``bump`` for two."""
    return "bump" if people == 2 else "walk"


def split_motion(motion) -> tuple[str, ...]:
    """The motions of a take, one per entry: ``"walk"`` -> ``("walk",)``,
    ``"a.bvh,b.bvh"`` -> ``("a.bvh", "b.bvh")``; a list or tuple of strings is kept as it is."""
    if isinstance(motion, (list, tuple)):
        return tuple(str(m) for m in motion)
    return tuple(part.strip() for part in str(motion).split(","))
