"""``[files]`` and ``[masks]`` values of ``scene.toml``: plain paths and file-name patterns.

A value is a path relative to the scene folder (or absolute). It may contain
placeholders in Python's format syntax:

- ``{camera}``: the camera's name in the calibration;
- ``{index}`` / ``{index1}``: the camera's 0-based / 1-based position in the
  calibration (before ``cameras`` selects or reorders);
- ``{frame}``: the frame number, parsed back out of the names of the files
  that match. An optional zero-padded width (``{frame:04d}``) means "at least
  that many digits, zero-padded"; without a width any run of digits is a frame
  number (``image0000.bmp`` and ``image0.bmp`` are both frame 0, and then a
  duplicate).

``{camera}``, ``{index}`` and ``{index1}`` take any format spec
(``{index1:02d}``). ``{{`` and ``}}`` are literal braces. ``{frame}`` may
appear in folder names too; every occurrence must give the same number.

Once ``{camera}`` / ``{index}`` / ``{index1}`` are filled in, a value without
``{frame}`` names a video (frames are its decode indices), an image folder
(files named ``<frame:06d>.<suffix>``) or a single image (frame 0: a
single-frame scene). Masks are images only.
"""

from __future__ import annotations

import glob
import os
import re
import string
from pathlib import Path

from stratapose.scene.sources import (IMAGE_SUFFIXES, VIDEO_SUFFIXES, CameraSource, image_source, list_images,
                                      probe_video)

__all__ = ["PLACEHOLDERS", "resolve_source", "fill_pattern"]

PLACEHOLDERS = ("camera", "index", "index1", "frame")
_FRAME_SPEC = re.compile(r"^(0(\d+))?d?$")


def fill_pattern(value: str, camera: str, index: int) -> tuple[list[str | tuple[str, int]], list[str]]:
    """Fill ``{camera}``, ``{index}``, ``{index1}`` of ``value``.

    Returns
    -------
    (pieces, problems) : pieces are literal strings and ``("frame", width)`` for each
        ``{frame}`` (width 0 when none is given); problems are messages without a prefix.
    """
    pieces: list[str | tuple[str, int]] = []
    problems: list[str] = []
    try:
        parsed = list(string.Formatter().parse(value))
    except ValueError as exc:
        return [], [f"{value!r} is not a valid pattern ({exc}; write {{{{ and }}}} for literal braces)"]
    values = {"camera": camera, "index": index, "index1": index + 1}
    for literal, name, spec, conversion in parsed:
        if literal:
            pieces.append(literal)
        if name is None:
            continue
        if conversion:
            problems.append(f"{{{name}!{conversion}}}: conversions are not allowed in a pattern")
            continue
        if name == "frame":
            m = _FRAME_SPEC.match(spec or "")
            if not m:
                problems.append(f"{{frame:{spec}}}: the frame's format spec must be d or 0<width>d "
                                f"(e.g. {{frame:04d}})")
                continue
            pieces.append(("frame", int(m.group(2)) if m.group(2) else 0))
        elif name in values:
            try:
                pieces.append(format(values[name], spec or ""))
            except ValueError as exc:
                problems.append(f"{{{name}:{spec}}}: bad format spec ({exc})")
        else:
            problems.append(f"{{{name}}}: unknown placeholder (known: "
                            + ", ".join("{" + p + "}" for p in PLACEHOLDERS) + ")")
    return pieces, problems


def _join(folder: Path, text: str) -> Path:
    return Path(os.path.normpath(folder / text))  # an absolute text stays absolute


def _match_frames(folder: Path, pieces: list[str | tuple[str, int]], camera: str, label: str,
                  shown: Path) -> tuple[CameraSource | None, list[str]]:
    """Glob the files matching a pattern with ``{frame}`` and parse their frame numbers."""
    rel = "".join(p if isinstance(p, str) else "\0" for p in pieces)
    base = "" if Path(rel.replace("\0", "0")).is_absolute() else str(folder).rstrip("/") + "/"
    literals = rel.split("\0")
    widths = [p[1] for p in pieces if not isinstance(p, str)]
    pattern = glob.escape(base) + "*".join(glob.escape(t) for t in literals)
    regex = re.compile(re.escape(base) + r"(\d+)".join(re.escape(t) for t in literals))
    suffix = Path(literals[-1]).suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return None, [f"{label}: {shown}: {{frame}} numbers images, and this names videos; name the video "
                      f"without {{frame}}"]
    problems: list[str] = []
    files: dict[int, Path] = {}
    for name in sorted(glob.glob(pattern)):
        m = regex.fullmatch(name)
        if not m:
            continue
        digits = m.groups()
        numbers = {int(d) for d in digits}
        if any(w and format(int(d), f"0{w}d") != d for d, w in zip(digits, widths)) or len(numbers) != 1:
            continue  # not this pattern's padding, or {frame} occurrences that disagree
        path = Path(name)
        if not path.is_file():
            continue
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            problems.append(f"{path}: matches {label} but is not an image "
                            f"({'|'.join(s[1:] for s in IMAGE_SUFFIXES)})")
            continue
        frame = numbers.pop()
        if frame in files:
            problems.append(f"{path}: frame {frame} of camera {camera} also matches as {files[frame]} ({label})")
            continue
        files[frame] = path
    if problems:
        return None, problems
    if not files:
        return None, [f"{label}: no file matches {shown} for camera {camera}"]
    found: list[str] = []
    return image_source(camera, shown, files, found), found


def resolve_source(folder: Path, camera: str, index: int, value: str, label: str,
                   video_ok: bool = True) -> tuple[CameraSource | None, list[str]]:
    """The frame source a ``[files]`` / ``[masks]`` value names for one camera.

    Parameters
    ----------
    folder : the scene folder (relative values are relative to it).
    camera, index : the camera's name and 0-based position in the calibration.
    value : the value (a path or a pattern).
    label : how to name the key in messages, e.g. ``"scene/scene.toml: files.\\"*\\""``.
    video_ok : False for masks (images only).

    Returns
    -------
    (source or None, problems) ; every problem names the file and key.
    """
    pieces, problems = fill_pattern(value, camera, index)
    if problems:
        return None, [f"{label}: {p}" for p in problems]
    shown = _join(folder, "".join(p if isinstance(p, str) else ("{frame}" if not p[1] else f"{{frame:0{p[1]}d}}")
                                  for p in pieces))
    if any(not isinstance(p, str) for p in pieces):
        return _match_frames(folder, pieces, camera, label, shown)
    path = shown
    if path.is_dir():
        return list_images(camera, path)
    if path.is_file():
        suffix = path.suffix.lower()
        if suffix in VIDEO_SUFFIXES and video_ok:
            return probe_video(camera, path)
        if suffix in IMAGE_SUFFIXES:  # a single image: frame 0 of a single-frame scene
            found: list[str] = []
            return image_source(camera, path, {0: path}, found), found
        kinds = "an image folder, an image" + (" or a video" if video_ok else "")
        return None, [f"{label}: {path} is not {kinds} (images: {'|'.join(s[1:] for s in IMAGE_SUFFIXES)}"
                      + (f"; videos: {'|'.join(s[1:] for s in VIDEO_SUFFIXES)})" if video_ok else ")")]
    return None, [f"{label}: {path} does not exist (camera {camera})"]
