"""Where a scene's frames and masks are: ``[files]``, ``[masks]``, ``[sync]`` and ``frames``.

Part of :func:`stratapose.scene.load.load_scene`; every function appends its
problems (each naming the file and the key) to ``problems``.

- ``[files]`` / ``[masks]``: camera name -> value, or ``"*"`` -> one value for
  every camera (a camera's own key wins); values are paths or patterns
  (:mod:`stratapose.scene.patterns`). Without ``[files]`` a camera's frames are
  in ``images/<camera>/`` or ``videos/<camera>.<ext>``; without ``[masks]``
  masks are ``masks/<camera>/<frame:06d>.png`` numbered by scene frame.
- ``[sync]``: camera name -> whole frames. ``cam_03 = 2``: scene frame ``k``
  is that camera's frame (file number or decode index) ``k + 2``, i.e. the
  camera started 2 frames before the others. Negative offsets for cameras
  that started late. Its ``[masks]`` entries are numbered like its frames, so
  the same offset applies to them. Scene frames below 0 are dropped.
- Scene frames: those present in every camera after the offsets (they need
  not be contiguous), or ``frames = [first, last]``, which must all be present.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from stratapose.cameras.rig import CameraRig
from stratapose.scene.patterns import resolve_source
from stratapose.scene.sources import CameraSource, discover_source, frame_ranges, read_image_info, size_problem

__all__ = ["file_table", "parse_sync", "camera_sources", "scene_frames", "mask_sources", "check_masks",
           "check_default_masks", "ALL_CAMERAS"]

#: the ``[files]`` / ``[masks]`` key for every camera
ALL_CAMERAS = "*"


def _key(table: str, name: str) -> str:
    return f'{table}."*"' if name == ALL_CAMERAS else f"{table}.{name}"


def file_table(cfg: Mapping[str, Any], table: str, where: str, problems: list[str]) -> dict[str, str] | None:
    """The ``[files]`` or ``[masks]`` table (None when absent); values must be strings."""
    value = cfg.get(table)
    if value is None:
        return None
    if not isinstance(value, dict):
        problems.append(f"{where}: {table}: expected a table camera name (or \"*\") -> path or pattern, "
                        f"got {value!r}")
        return {}
    out = {}
    for name, v in value.items():
        if isinstance(v, str) and v:
            out[name] = v
        else:
            problems.append(f"{where}: {_key(table, name)}: expected a path or pattern (a string), got {v!r}")
    return out


def _check_names(table: Mapping[str, str], name: str, all_names: Sequence[str], where: str,
                 problems: list[str]) -> None:
    for cam in table:
        if cam != ALL_CAMERAS and cam not in all_names:
            problems.append(f"{where}: {_key(name, cam)}: {cam!r} is not a camera of the calibration "
                            f"({', '.join(all_names)}; \"*\" for every camera)")


def parse_sync(cfg: Mapping[str, Any], all_names: Sequence[str], where: str, problems: list[str]) -> dict[str, int]:
    """The ``[sync]`` table: camera name -> whole-frame offset."""
    value = cfg.get("sync")
    if value is None:
        return {}
    if not isinstance(value, dict):
        problems.append(f"{where}: sync: expected a table camera name -> whole frames, got {value!r}")
        return {}
    out = {}
    for cam, k in value.items():
        if cam not in all_names:
            problems.append(f"{where}: sync.{cam}: {cam!r} is not a camera of the calibration "
                            f"({', '.join(all_names)})")
        elif not isinstance(k, int) or isinstance(k, bool):
            problems.append(f"{where}: sync.{cam}: expected a whole number of frames, got {k!r}")
        else:
            out[cam] = int(k)
    return out


def camera_sources(folder: Path, rig: CameraRig, all_names: Sequence[str], files: Mapping[str, str] | None,
                   sync: Mapping[str, int], policy: str, where: str, problems: list[str]
                   ) -> tuple[dict[str, CameraSource], list[str]]:
    """The frame source of every camera (rig order) and the cameras to pad; checks first-frame sizes."""
    files = files or {}
    _check_names(files, "files", all_names, where, problems)
    sources: dict[str, CameraSource] = {}
    padded: list[str] = []
    for cam in rig:
        name = cam.name if cam.name in files else ALL_CAMERAS
        if name in files:
            src, found = resolve_source(folder, cam.name, list(all_names).index(cam.name), files[name],
                                        f"{where}: {_key('files', name)}")
        else:
            src, found = discover_source(folder, cam.name, None, where)
        problems.extend(found)
        if src is None:
            continue
        if cam.name in sync:
            src = dataclasses.replace(src, offset=sync[cam.name])
            if not src.scene_frames:
                problems.append(f"{where}: sync.{cam.name}: offset {src.offset} leaves no frame of {src.path} "
                                f"(its frames: {frame_ranges(src.frames)})")
                continue
        sources[cam.name] = src
        if src.size is not None:
            p = size_problem(src.size, cam.size, policy, src.describe(src.frames[0]))
            if p:
                problems.append(p)
            elif src.size != cam.size:
                padded.append(cam.name)
    return sources, padded


def _shifted(src: CameraSource) -> str:
    return f" after sync offset {src.offset}" if src.offset else ""


def scene_frames(cfg: Mapping[str, Any], sources: Mapping[str, CameraSource], where: str,
                 problems: list[str]) -> range | tuple[int, ...] | None:
    """The scene's frames: a ``range`` when contiguous, else a sorted tuple."""
    given = cfg.get("frames")
    if given is not None:
        if (not isinstance(given, list) or len(given) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) for v in given)
                or given[0] < 0 or given[0] > given[1]):
            problems.append(f"{where}: frames: expected [first, last] (inclusive, 0 <= first <= last), "
                            f"got {given!r}")
            given = None
    if not sources:
        return range(given[0], given[1] + 1) if given else None
    if given is not None:
        frames = range(given[0], given[1] + 1)
        for src in sources.values():
            missing = set(frames) - set(src.scene_frames)
            if missing:
                problems.append(f"{src.path}: camera {src.camera}: frames {frame_ranges(missing)} of "
                                f"frames = {given} in {where} are missing (present{_shifted(src)}: "
                                f"{frame_ranges(src.scene_frames)})")
        return frames
    common = set.intersection(*(set(s.scene_frames) for s in sources.values()))
    if not common:
        problems.append(f"{where}: no frame is present in every camera ("
                        + "; ".join(f"{s.camera}: {frame_ranges(s.scene_frames)}" for s in sources.values()) + ")")
        return None
    ordered = sorted(common)
    if ordered[-1] - ordered[0] + 1 == len(ordered):
        return range(ordered[0], ordered[-1] + 1)
    return tuple(ordered)


def mask_sources(folder: Path, rig: CameraRig, all_names: Sequence[str], masks: Mapping[str, str],
                 sync: Mapping[str, int], where: str, problems: list[str]) -> dict[str, CameraSource]:
    """The ``[masks]`` source of every camera (images only; the camera's sync offset applies)."""
    _check_names(masks, "masks", all_names, where, problems)
    out: dict[str, CameraSource] = {}
    for cam in rig:
        name = cam.name if cam.name in masks else ALL_CAMERAS
        if name not in masks:
            problems.append(f"{where}: masks: no entry for camera {cam.name} (give masks.{cam.name} "
                            f"or masks.\"*\")")
            continue
        src, found = resolve_source(folder, cam.name, list(all_names).index(cam.name), masks[name],
                                    f"{where}: {_key('masks', name)}", video_ok=False)
        problems.extend(found)
        if src is not None:
            out[cam.name] = dataclasses.replace(src, offset=sync.get(cam.name, 0))
    return out


def _check_mask_file(path: Path, expected: tuple[int, int], policy: str, problems: list[str]) -> None:
    info = read_image_info(path)
    if info is None:
        problems.append(f"{path}: cannot read mask image")
        return
    if info.depth != 8:
        problems.append(f"{path}: a mask must be an 8-bit image (one channel, or colour read as grey), "
                        f"got {info.channels} channel(s) of {info.depth} bits")
    p = size_problem(info.size, expected, policy, str(path))
    if p:
        problems.append(p)


def check_masks(rig: CameraRig, sources: Mapping[str, CameraSource], frames: Sequence[int], policy: str,
                where: str, masks: Mapping[str, str], problems: list[str]) -> None:
    """Segmentation ``masks`` with ``[masks]``: every scene frame has a mask; the first is 8-bit and sized."""
    for cam in rig:
        src = sources.get(cam.name)
        if src is None:
            continue
        key = _key("masks", cam.name if cam.name in masks else ALL_CAMERAS)
        missing = [f for f in frames if src.native(f) not in src.files]
        if missing:
            problems.append(f"{where}: {key}: {src.path}: masks of camera {cam.name} for scene frames "
                            f"{frame_ranges(missing)} are missing{_shifted(src)} (present: "
                            f"{frame_ranges(src.frames)})")
        present = [f for f in frames if src.native(f) in src.files]
        if present:
            _check_mask_file(src.files[src.native(present[0])], cam.size, policy, problems)


def check_default_masks(folder: Path, rig: CameraRig, frames: Sequence[int], policy: str,
                        problems: list[str]) -> None:
    """Segmentation ``masks`` without ``[masks]``: ``masks/<camera>/<frame:06d>.png`` for every scene frame."""
    for cam in rig:
        mdir = folder / "masks" / cam.name
        if not mdir.is_dir():
            problems.append(f"{mdir}: missing: segmentation method 'masks' needs masks for camera {cam.name} "
                            f"(or a [masks] table in scene.toml)")
            continue
        missing = [f for f in frames if not (mdir / f"{f:06d}.png").is_file()]
        if missing:
            problems.append(f"{mdir}: masks of frames {frame_ranges(missing)} are missing "
                            f"(expected <frame:06d>.png)")
        first = mdir / f"{frames[0]:06d}.png"
        if first.is_file():
            _check_mask_file(first, cam.size, policy, problems)
