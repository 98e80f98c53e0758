"""Fingerprints of a run's inputs, recorded in ``run.json`` and checked by ``--resume``.

``run.json`` key ``"inputs"`` (format 2, optional: older files lack it)::

    {"files":  {"scene.toml": "sha256:...", "calibration.toml": "sha256:...",
                "people/alice.toml": "sha256:...", "people/alice.colour.npz": "sha256:...",
                "init.json": "...", "backgrounds/cam0.png": "...", "mattes/cam0.png": "...",
                "<config>": "sha256:..."},
     "frames": {"cam0": "sha256:...", ...},     # one digest per camera over its frames
     "masks":  {"cam0": "sha256:...", ...},     # idem for label masks (method "masks")
     "frames_by": "stat" | "content"}

``files`` holds content hashes (SHA-256) of every small input: scene.toml, the calibration
files, everything under ``people/`` (person files, colour and torso models), init.json,
``backgrounds/`` and ``mattes/``; ``<config>`` hashes the effective config. Frames and masks
are many and large: each camera's digest is taken over the ``path size mtime`` line of every
tracked frame (``frames_by = "stat"``), or over the files' content hashes with ``--verify``
(``"content"``). The per-file entries behind the digests go to ``OUT/inputs.json`` (written
once per run) so that a refused resume names the first frame that changed.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

__all__ = ["fingerprint", "compare", "INPUTS_FILE"]

INPUTS_FILE = "inputs.json"
_DIRS = ("people", "backgrounds", "mattes")


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


def _rel(path: Path, folder: Path) -> str:
    try:
        return Path(path).resolve().relative_to(folder.resolve()).as_posix()
    except ValueError:
        return str(Path(path).resolve())


def _frame_files(scene: Any, frames: range) -> tuple[dict[str, list[Path]], dict[str, list[Path]]]:
    """Per camera, the frame files (a video once) and the mask files of ``frames``."""
    from stratapose.scene.reader import FrameReader

    images: dict[str, list[Path]] = {}
    masks: dict[str, list[Path]] = {}
    reader = FrameReader(scene)
    use_masks = getattr(scene.segmentation, "method", None) == "masks"
    for name in scene.rig.names:
        src = scene.sources[name]
        if src.kind == "images":
            images[name] = [src.files[src.native(f)] for f in frames if src.native(f) in src.files]
        else:
            images[name] = [Path(src.path)]
        if use_masks:
            masks[name] = [reader.mask_path(name, f) for f in frames]
    return images, masks


def _entry(path: Path, verify: bool) -> str:
    try:
        if verify:
            return _sha(path)
        st = os.stat(path)
        return f"{st.st_size} {st.st_mtime_ns}"
    except OSError:
        return "absent"


def fingerprint(scene: Any, config: dict, frames: range, verify: bool = False
                ) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """The ``inputs`` record of a run (see the module) and the per-file detail for
    ``inputs.json``; None for a frame source without a scene folder.

    Parameters
    ----------
    scene : a loaded :class:`~stratapose.scene.model.Scene`.
    config : the effective config.
    frames : the tracked frames (inclusive range from the init frame).
    verify : hash the content of every frame and mask instead of its size and mtime.
    """
    folder = getattr(scene, "folder", None)
    if folder is None or not hasattr(scene, "sources") or not hasattr(scene, "rig"):
        return None
    folder = Path(folder)
    files: dict[str, str] = {}
    small = [folder / "scene.toml", folder / "init.json"]
    calib = scene.config.get("calibration")
    small += [folder / c for c in ([calib] if isinstance(calib, str) else list(calib or []))]
    for d in _DIRS:
        if (folder / d).is_dir():
            small += sorted(p for p in (folder / d).rglob("*") if p.is_file())
    for p in small:
        if p.is_file():
            files[_rel(p, folder)] = _sha(p)
    files["<config>"] = "sha256:" + hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()
    images, masks = _frame_files(scene, frames)
    detail: dict[str, Any] = {"frames": {}, "masks": {}}
    record: dict[str, Any] = {"files": files, "frames": {}, "masks": {},
                              "frames_by": "content" if verify else "stat"}
    for kind, table in (("frames", images), ("masks", masks)):
        for cam, paths in table.items():
            entries = {_rel(p, folder): _entry(p, verify) for p in paths}
            h = hashlib.sha256()
            for k, v in entries.items():
                h.update(f"{k} {v}\n".encode())
            record[kind][cam] = "sha256:" + h.hexdigest()
            detail[kind][cam] = entries
    return record, detail


def compare(old: dict[str, Any], new: dict[str, Any], old_detail: dict[str, Any] | None,
            kept: int | None = None) -> list[str]:
    """What changed between two ``inputs`` records, one phrase per change (empty: none).

    With ``old_detail`` (the old ``inputs.json``, per-file entries in frame order) and
    ``kept`` (the number of frames kept by the resume), only the first ``kept`` frames and
    masks of each camera count (later ones have not been tracked yet: repairing them is
    fine) and the first changed file is named; a video counts whole. Without them, each
    camera's digest is compared and the camera named.
    """
    changed: list[str] = []
    a, b = old.get("files", {}), new.get("files", {})
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            what = "the config" if k == "<config>" else k
            state = "added" if k not in a else "removed" if k not in b else "content changed"
            changed.append(f"{what} ({state})")
    if old.get("frames_by") != new.get("frames_by"):
        return changed  # stat and content digests are not comparable: the files above still are
    for kind in ("frames", "masks"):
        oa, ob = old.get(kind, {}), new.get(kind, {})
        for cam in sorted(set(oa) | set(ob)):
            if oa.get(cam) == ob.get(cam):
                continue
            first = None
            noun = "frame" if kind == "frames" else "mask"
            how = "size or modification time" if new.get("frames_by") == "stat" else "content"
            if old_detail is not None and new.get("_detail") is not None and cam in old_detail.get(kind, {}):
                da = list(old_detail[kind][cam].items())
                db = list(new["_detail"].get(kind, {}).get(cam, {}).items())
                if kept is not None and len(da) > 1:
                    da, db = da[:kept], db[:kept]
                first = next((ka for (ka, va), (kb, vb) in zip(da, db) if (ka, va) != (kb, vb)), None)
                if first is None and len(da) == len(db):
                    continue  # only frames not tracked yet changed
                first = first or f"of camera {cam}"
            changed.append(f"{noun} {first} ({how} changed)" if first else f"{kind} of camera {cam} ({how} changed)")
    return changed
