"""Writing a new scene folder around existing recordings (``stratapose scene new``).

:func:`write_scene_folder` writes ``scene.toml`` (paths to the recordings and the
calibration, relative to the new folder; nothing is copied) and one person file
``people/<id>.toml`` per person. It writes no ``init.json``: that is ``stratapose init``'s
job. Validation is :func:`stratapose.scene.load.load_scene`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

from stratapose.body.person import Person
from stratapose.cameras.calibration.load import FORMATS as CALIBRATION_FORMATS
from stratapose.errors import InputError
from stratapose.scene.load import PERSON_ID, UP_AXES
from stratapose.scene.patterns import fill_pattern
from stratapose.scene.sources import SIZE_POLICIES

__all__ = ["write_scene_folder", "DEFAULT_HEIGHT", "DEFAULT_FPS"]

#: metres, a person's height when none is given
DEFAULT_HEIGHT = 1.75
#: frames per second when neither --fps nor a video says
DEFAULT_FPS = 25.0


def _quote(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)  # a JSON string is a TOML basic string


def _relative(path: str, folder: Path) -> str:
    """``path`` (relative to the working directory, or absolute; may hold ``{...}``) as seen
    from ``folder``: relative when possible, else absolute."""
    absolute = os.path.abspath(path)
    try:
        return Path(os.path.relpath(absolute, folder.resolve())).as_posix()
    except ValueError:  # another drive
        return Path(absolute).as_posix()


def _check_pattern(pattern: str, flag: str) -> None:
    _, problems = fill_pattern(pattern, "camera", 0)
    if problems:
        raise InputError(f"{flag} {pattern}: " + "; ".join(problems))


def _video_fps(pattern: str) -> float | None:
    """The frame rate of the first camera's video when ``pattern`` names videos."""
    import cv2

    pieces, problems = fill_pattern(pattern, "camera", 0)
    if problems or any(not isinstance(p, str) for p in pieces):
        return None
    path = "".join(pieces)
    if not os.path.isfile(path):
        return None
    cap = cv2.VideoCapture(path)
    try:
        fps = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return float(fps) if fps and math.isfinite(fps) and 0 < fps < 1000 else None


def person_ids(people: int | None, ids: Sequence[str] | None) -> list[str]:
    """``--person ID ...`` or ``--people N`` (ids ``person1``..``personN``; default one person)."""
    if ids:
        out = list(ids)
        for pid in out:
            if not PERSON_ID.match(pid):
                raise InputError(f"--person {pid!r}: an id is letters, digits, _ and - only")
        if len(set(out)) != len(out):
            raise InputError(f"--person {' '.join(out)}: an id appears twice")
        if people is not None and people != len(out):
            raise InputError(f"--people {people} and {len(out)} --person ids disagree")
        return out
    n = 1 if people is None else people
    if n < 1:
        raise InputError(f"--people must be at least 1, got {n}")
    return [f"person{i + 1}" for i in range(n)]


def write_scene_folder(folder: str | Path, calibration: Sequence[str], frames: str, *, masks: str | None = None,
                       people: Sequence[str] = ("person1",), heights: Sequence[float] = (),
                       fps: float | None = None, calibration_format: str | None = None, up: str = "+z",
                       size_policy: str = "error", force: bool = False) -> Path:
    """Write ``scene.toml`` and ``people/<id>.toml`` in ``folder``; returns ``scene.toml``'s path.

    Parameters
    ----------
    folder : the scene folder (made when absent).
    calibration : calibration file(s), relative to the working directory or absolute.
    frames : the ``[files]`` ``"*"`` value: a path or pattern (relative to the working directory).
    masks : the ``[masks]`` ``"*"`` value, or None.
    people : person ids, in ``[[people]]`` order.
    heights : one height in metres for everyone, or one per person (default 1.75).
    fps : frame rate (default: the first video's, else 25).
    calibration_format : written as ``calibration_format`` when given.
    up, size_policy : written as such.
    force : overwrite an existing ``scene.toml`` and person files.

    Raises
    ------
    InputError
        naming the flag or file.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: exists and is not a folder")
    toml = folder / "scene.toml"
    if toml.exists() and not force:
        raise InputError(f"{toml}: exists (use --force to overwrite)")
    if not calibration:
        raise InputError("--calibration: give the calibration file(s)")
    for c in calibration:
        if not os.path.isfile(c):
            raise InputError(f"--calibration {c}: file not found")
    if calibration_format is not None and calibration_format not in CALIBRATION_FORMATS:
        raise InputError(f"--format {calibration_format}: expected one of {' | '.join(CALIBRATION_FORMATS)}")
    if up not in UP_AXES:
        raise InputError(f"--up {up}: expected one of {' '.join(UP_AXES)}")
    if size_policy not in SIZE_POLICIES:
        raise InputError(f"--size-policy {size_policy}: expected one of {' | '.join(SIZE_POLICIES)}")
    _check_pattern(frames, "--frames")
    if masks is not None:
        _check_pattern(masks, "--masks")
    heights = list(heights) or [DEFAULT_HEIGHT]
    if len(heights) == 1:
        heights = heights * len(people)
    if len(heights) != len(people):
        raise InputError(f"--height: give one height or one per person ({len(people)}), got {len(heights)}")
    for h in heights:
        if not math.isfinite(h) or not 0.5 <= h <= 2.5:
            raise InputError(f"--height {h}: expected a standing height in metres (0.5 to 2.5)")
    if fps is None:
        fps = _video_fps(frames) or DEFAULT_FPS
    if not math.isfinite(fps) or fps <= 0:
        raise InputError(f"--fps {fps}: expected a positive frame rate")
    for pid in people:
        path = folder / "people" / f"{pid}.toml"
        if path.exists() and not force:
            raise InputError(f"{path}: exists (use --force to overwrite)")

    folder.mkdir(parents=True, exist_ok=True)
    calib = [_relative(c, folder) for c in calibration]
    lines = ["# written by `stratapose scene new`; the recordings stay where they are", "format_version = 1",
             f"name = {_quote(folder.resolve().name)}", f"fps = {float(fps)!r}", f"up = {_quote(up)}",
             "calibration = " + (_quote(calib[0]) if len(calib) == 1 else "[" + ", ".join(map(_quote, calib)) + "]")]
    if calibration_format is not None:
        lines.append(f"calibration_format = {_quote(calibration_format)}")
    lines.append(f"size_policy = {_quote(size_policy)}")
    lines += ["", "[files]", f'"*" = {_quote(_relative(frames, folder))}']
    if masks is not None:
        lines += ["", "[masks]", f'"*" = {_quote(_relative(masks, folder))}', "", "[segmentation]",
                  'method = "masks"']
    for pid in people:
        lines += ["", "[[people]]", f"id = {_quote(pid)}", f"model = {_quote(f'people/{pid}.toml')}"]
    (folder / "people").mkdir(exist_ok=True)
    for pid, h in zip(people, heights):
        Person.from_height(pid, float(h))  # checks the id and height as a person file would
        (folder / "people" / f"{pid}.toml").write_text(
            f"# lengths and radii are derived from height (Drillis & Contini) until measured\n"
            f"format_version = 1\nid = {_quote(pid)}\nheight = {float(h)!r}\n", encoding="utf-8")
    toml.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return toml
