"""Checks before a run starts: seed, config names, a memory estimate, and warnings.

:func:`preflight` is what :func:`stratapose.tracking.run.track_to_folder` calls before it builds
the tracker. Errors are :class:`~stratapose.errors.InputError` (exit 2) naming the flag, file or
key; the warnings name the camera, person or key and let the run go on:

- every cue weight of the run is 0 (the fitness is then flat: particles drift);
- a camera sees no joint of any person at the init frame (facing away, or a wrong pose);
- a person's init joints are outside every view (``init.json`` in the wrong units or frame).

Memory: the particle state and the cue evaluation need about :data:`BYTES_PER_PARTICLE` per
particle and person (measured with ``/usr/bin/time -f %M stratapose track`` at 1 000 to 40 000
particles: 5.7-8 kB with the OpenCL kernels, 40-45 kB with the NumPy reference, which
evaluates every particle at once), on top of :data:`BASE_BYTES`. A run whose estimate exceeds
the machine's physical memory is refused; one above the memory available now is warned about.
"""

from __future__ import annotations

import logging
import os
from typing import Any

import numpy as np

from stratapose.errors import InputError

log = logging.getLogger("stratapose.track")

__all__ = ["preflight", "check_seed", "check_config", "memory_estimate", "BYTES_PER_PARTICLE", "BASE_BYTES"]

#: bytes per particle and person, by cue backend (see the module docstring)
BYTES_PER_PARTICLE = {"opencl": 9_000, "numpy": 48_000}
#: the interpreter, the libraries and the frame buffers
BASE_BYTES = 250 * 2**20


def check_seed(seed: Any, flag: str = "--seed") -> int:
    """A seed must be an integer >= 0 (``numpy.random.default_rng``)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"{flag} must be an integer >= 0, got {seed!r}")
    return int(seed)


def check_config(cfg: dict[str, Any], source: str, registry: Any = None) -> None:
    """Names in the config that only the plugin registry can check: the cues of ``tracker.cues``
    and the built-in cues' ``[cue.*]`` settings; errors name ``source`` (the file)."""
    from stratapose.errors import PluginError
    from stratapose.plugin.registry import load_registry

    try:
        reg = registry or load_registry(strict=bool(cfg["tracker"]["strict_plugins"]))
    except PluginError:
        return  # the tracker reports a broken plugin itself
    for name in cfg["tracker"]["cues"]:
        try:
            reg.cue(name)
        except PluginError as exc:
            raise InputError(f"{source}: tracker.cues: {exc}") from None
    from stratapose.plugins.cues import EDGE_CUES, cue_settings

    weight_keys = {"edge" if c in EDGE_CUES else c for c in cfg["tracker"]["cues"]} | {"overlap", "edge", "colour"}
    for key in cfg["weights"]:
        if key in EDGE_CUES and key != "edge":
            raise InputError(f"{source}: [weights] {key}: the edge cues ({', '.join(sorted(EDGE_CUES))}) share the "
                             f"weight key \"edge\"; write edge = ... instead")
        if key not in weight_keys:
            raise InputError(f"{source}: [weights] {key}: not a cue of tracker.cues {list(cfg['tracker']['cues'])} "
                             f"(a misspelt cue name?); known weight keys: {sorted(weight_keys)}")

    try:
        cue_settings(cfg)
    except InputError as exc:
        raise InputError(f"{source}: {str(exc).removeprefix('config ')}") from None


def _physical_memory() -> tuple[int | None, int | None]:
    """(total, available) bytes of this machine, None where unknown."""
    total = avail = None
    try:
        with open("/proc/meminfo") as fh:
            info = {ln.split(":")[0]: int(ln.split()[1]) * 1024 for ln in fh if ln.split()[1:2]}
        total, avail = info.get("MemTotal"), info.get("MemAvailable")
    except (OSError, ValueError, IndexError):
        try:
            total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            pass
    return total, avail


def memory_estimate(particles: int, people: int, backend: str) -> int:
    """Bytes a run needs, about (see the module docstring)."""
    per = BYTES_PER_PARTICLE["numpy" if backend == "numpy" else "opencl"]
    return BASE_BYTES + int(particles) * max(int(people), 1) * per


def _gb(n: float) -> str:
    return f"{n / 2**30:.1f} GB"


def check_memory(particles: int, people: int, backend: str, total: int | None = None,
                 available: int | None = None) -> int:
    """Refuse (InputError) a particle count whose estimate exceeds physical memory; warn
    above the available memory. Returns the estimate in bytes."""
    need = memory_estimate(particles, people, backend)
    if total is None and available is None:
        total, available = _physical_memory()
    if total is not None and need > total:
        per = BYTES_PER_PARTICLE["numpy" if backend == "numpy" else "opencl"]
        fit = max(2, int((total - BASE_BYTES) * 0.8 / (max(people, 1) * per)))
        who = f"{people} {'person' if people == 1 else 'people'}"
        raise InputError(f"tracker.particles = {particles} for {who}: the run needs about {_gb(need)} of memory "
                         f"(backend {backend}), this machine has {_gb(total)}; use at most about {fit} particles "
                         f"(--particles)")
    if available is not None and need > available:
        log.warning("tracker.particles = %d: the run needs about %s of memory, %s is available now",
                    particles, _gb(need), _gb(available))
    return need


def _view_warnings(scene: Any) -> None:
    rig = getattr(scene, "rig", None)
    if rig is None or getattr(scene, "init", None) is None:
        return
    try:
        joints = np.asarray(scene.init_joints(), float)  # (P, 15, 3)
    except Exception:  # the tracker reports a bad init itself
        return
    ids = list(getattr(scene, "person_ids", ()))
    seen = np.zeros(joints.shape[:2], bool)  # (P, 15): in some view
    for cam in rig:
        X = joints.reshape(-1, 3)
        front = cam.depth(X) > 0
        uv = cam.project(X)
        inside = front & cam.in_image(uv)
        seen |= inside.reshape(joints.shape[:2])
        if not inside.any():
            log.warning("camera %s sees no joint of any person at the init frame (facing away, or a wrong "
                        "calibration?)", cam.name)
    for k, pid in enumerate(ids):
        if not seen[k].any():
            centre = joints[k].mean(0)
            log.warning("person %s: every init.json joint is outside every camera's view (centre at %s m; "
                        "wrong units or frame?)", pid, np.round(centre, 2).tolist())


def preflight(scene: Any, cfg: dict[str, Any], seed: Any, backend: str) -> None:
    """Check the seed and the memory estimate, and log the warnings of the module docstring."""
    check_seed(seed, "seed")
    cues = list(cfg["tracker"]["cues"])
    weights = {("edge" if c in ("edge", "edge-dt") else c): float(cfg["weights"].get(
        "edge" if c in ("edge", "edge-dt") else c, 1.0)) for c in cues}
    if weights and all(w == 0 for w in weights.values()):
        log.warning("config [weights]: every cue weight of the run is 0 (%s): the fitness is flat",
                    ", ".join(f"{k} = 0" for k in weights))
    people = len(getattr(scene, "people", ()) or ()) or 1
    check_memory(int(cfg["tracker"]["particles"]), people, backend)
    _view_warnings(scene)
