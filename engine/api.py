"""The library API: load a scene and a config, track, resume from a checkpoint.

Example::

    import stratapose

    scene = stratapose.load_scene("takes/bump")
    config = stratapose.load_config(overrides={"tracker": {"particles": 300}})
    for result in stratapose.track(scene, config, seed=1):
        print(result.frame, result.people["alice"].joints[0])

Everything here is also what the ``stratapose`` commands use. See docs/api.md.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.errors import InputError

__all__ = ["load_scene", "load_config", "track", "Tracker", "FrameResult", "PersonPose", "Checkpoint"]


def load_scene(folder: str | Path, *, truth: bool = False):
    """Read and validate a scene folder (:class:`stratapose.scene.Scene`).

    Parameters
    ----------
    folder : the scene folder (``scene.toml`` in it).
    truth : also check ``groundtruth.jsonl`` (the tracker never reads it).

    Raises
    ------
    SceneError
        Listing every problem with its path (exit 2 from the commands).
    """
    from stratapose.scene.load import load_scene as _load

    return _load(folder, truth=truth)


def load_config(path: str | Path | None = None, *, preset: str = "default",
                overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The effective tracker config: defaults, then ``preset``, then the file, then
    ``overrides`` (a dict shaped like ``tracker.toml``), validated with the command line's
    errors (unknown keys and bad values name the file or "overrides" and the key)."""
    from stratapose.tracking.config import _merge, load_config as _load, validate

    cfg = _load(path, preset=preset)
    if overrides:
        validate(dict(overrides), "overrides")
        cfg = validate(_merge(cfg, dict(overrides)), "overrides")
    return cfg


@dataclass(frozen=True)
class PersonPose:
    """One person's estimate at one frame.

    Attributes
    ----------
    params : (P,) float64
        The body model's parameters.
    joints : (J, 3) float64
        World joints in metres; the first 15 are the conventions' (pelvis, thorax, head, ...).
    confidence : dict
        Part -> the best fitness of that part at its weighting step.
    lost : tuple of str
        The parts the tracker flags as lost.
    """

    params: np.ndarray
    joints: np.ndarray
    confidence: dict[str, float]
    lost: tuple[str, ...]


@dataclass(frozen=True)
class FrameResult:
    """The estimates of one frame: ``frame``, ``people`` (id -> :class:`PersonPose`) and
    ``absent``, the ids the tracker reports absent in this frame (out of the volume, not
    found: not in ``people``; ``{"absent": true}`` in ``poses.jsonl``)."""

    frame: int
    people: dict[str, PersonPose]
    absent: tuple[str, ...] = ()


@dataclass(frozen=True)
class Checkpoint:
    """The tracker's state after ``frame`` (particles, flags, random generator): resuming from
    it gives the same output as an uninterrupted run."""

    frame: int
    state: dict[str, np.ndarray]
    rng_state: dict

    def save(self, folder: str | Path) -> Path:
        """Write ``folder/checkpoint.npz`` atomically (the format ``stratapose track`` keeps)."""
        from stratapose.tracking import output

        folder = Path(folder)
        output.save_checkpoint(folder, self.frame, self.state, self.rng_state)
        return folder / output.CHECKPOINT

    @classmethod
    def load(cls, folder: str | Path) -> Checkpoint:
        """Read ``folder/checkpoint.npz`` (e.g. a ``stratapose track`` output folder)."""
        from stratapose.tracking import output

        frame, state, rng = output.load_checkpoint(Path(folder))
        return cls(frame, state, rng)


def _as_source(scene: Any, init: Any):
    """A Scene or frame source from a folder path, a Scene or a frame source; ``init``
    (a frame object or a path to one) replaces the start pose."""
    import dataclasses
    import json

    from stratapose.scene.frame_objects import check_frame_object
    from stratapose.scene.model import Scene

    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    if not isinstance(scene, Scene) and not all(hasattr(scene, a) for a in ("rig", "people", "init", "read")):
        raise InputError(f"track: scene must be a scene folder, a Scene or a frame source, got {type(scene).__name__}")
    if init is None:
        return scene
    if isinstance(init, (str, Path)):
        try:
            init = json.loads(Path(init).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"{init}: cannot read the init pose ({exc})") from None
    problems = check_frame_object(init, "init", [p.id for p in scene.people], complete=True)
    if problems:
        raise InputError("\n".join(problems))
    if dataclasses.is_dataclass(scene):  # a Scene or a MemorySource: a copy, the caller's is unchanged
        return dataclasses.replace(scene, init=init)
    scene.init = init
    return scene


def _config(config: Any) -> dict[str, Any]:
    from stratapose.tracking.config import validate

    if config is None or isinstance(config, (str, Path)):
        return load_config(config)
    if isinstance(config, Mapping):
        return validate(dict(config), "config")
    raise InputError(f"track: config must be None, a path or a dict, got {type(config).__name__}")


class Tracker:
    """The tracker as a context manager.

    Parameters
    ----------
    scene : str, Path, Scene or frame source
        A scene folder, a loaded scene, or a :class:`stratapose.MemorySource` (any object with
        ``rig``, ``people``, ``fps``, ``frames``, ``init``, ``segmentation``, ``read`` and
        ``read_masks``).
    config : None, path or dict
        ``tracker.toml`` or an effective config (:func:`load_config`).
    seed : int
        The run's seed (one ``numpy.random.Generator``): same seed and input, same output.
    backend, device, threads
        ``"auto"`` (OpenCL when a device exists, else NumPy), ``"opencl"`` or ``"numpy"``; an
        OpenCL device name (substring); PoCL's thread count.
    init : dict or path, optional
        A frame object replacing the scene's start pose.
    resume : Checkpoint, optional
        Continue after ``resume.frame``.
    registry : optional
        A plugin registry (:func:`stratapose.plugin.registry.load_registry`).

    Example::

        with stratapose.Tracker("takes/bump", seed=0) as tracker:
            for result in tracker.track():
                ...
            checkpoint = tracker.checkpoint()
    """

    def __init__(self, scene: Any, config: Any = None, *, seed: int = 0, backend: str = "auto",
                 device: str | None = None, threads: int | None = None, init: Any = None,
                 resume: Checkpoint | None = None, registry: Any = None) -> None:
        from stratapose.tracking.tracker import Tracker as _Tracker

        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise InputError(f"seed must be an integer >= 0, got {seed!r}")
        if threads is not None and (not isinstance(threads, int) or threads < 1):
            raise InputError(f"threads must be an integer >= 1, got {threads!r}")
        from stratapose.scene.model import Scene
        from stratapose.tracking.run import check_trackable

        self.source = _as_source(scene, init)
        if isinstance(self.source, Scene):
            check_trackable(self.source)
        self.config = _config(config)
        self._tracker = _Tracker(self.source, self.config, backend=backend, device=device, threads=threads,
                                 seed=int(seed), registry=registry)
        self._tracker.setup()
        self._last: int | None = None
        if resume is not None:
            self._tracker.restore(resume.state, resume.rng_state)
            self._last = resume.frame

    @property
    def layout(self):
        """The body layout (parameter names, parts, joints)."""
        return self._tracker.layout

    @property
    def bodies(self) -> list:
        """Each person's body model."""
        return list(self._tracker.bodies)

    def track(self, frames: Iterable[int] | None = None) -> Iterator[FrameResult]:
        """Track ``frames`` (default: every frame of the source after the init frame, or after
        the checkpoint's frame); yields a :class:`FrameResult` per frame."""
        if frames is None:
            start = self.source.init_frame if self._last is None else self._last + 1
            frames = range(start, self.source.frames.stop)
        layout = self._tracker.layout
        for f, est in self._tracker.frames(frames):
            self._last = f
            yield FrameResult(f, {pid: PersonPose(np.array(e["params"], float), np.array(e["joints"], float),
                                                  {p: float(c) for p, c in zip(layout.parts, e["confidence"])},
                                                  tuple(e["lost"]))
                                  for pid, e in est.items() if e.get("absent") is not True},
                              tuple(pid for pid, e in est.items() if e.get("absent") is True))

    def checkpoint(self) -> Checkpoint:
        """The state after the last tracked frame."""
        if self._last is None:
            raise InputError("checkpoint: no frame tracked yet")
        t = self._tracker
        return Checkpoint(self._last, t.state(), t.rng.bit_generator.state)

    def close(self) -> None:
        self._tracker.close()

    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def track(scene: Any, config: Any = None, *, seed: int = 0, frames: Iterable[int] | None = None,
          backend: str = "auto", device: str | None = None, threads: int | None = None, init: Any = None,
          resume: Checkpoint | None = None, registry: Any = None) -> Iterator[FrameResult]:
    """Track every person of ``scene``; yields a :class:`FrameResult` per frame.

    Parameters are those of :class:`Tracker`; ``frames`` as :meth:`Tracker.track`. The tracker
    is closed when the iterator is exhausted or closed.
    """
    with Tracker(scene, config, seed=seed, backend=backend, device=device, threads=threads, init=init,
                 resume=resume, registry=registry) as tracker:
        yield from tracker.track(frames)
