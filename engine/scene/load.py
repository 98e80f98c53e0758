"""Reading and validating a scene folder into a :class:`~stratapose.scene.model.Scene`.

Frame objects are checked by :mod:`stratapose.scene.frame_objects`.

:func:`load_scene` reads ``scene.toml``, the calibration, the people, the
frame sources and the frame objects of a scene folder (formats in the
conventions, "Scene folder"), collects every problem it finds, each with its
path (file, and key or line number), and raises one
:class:`~stratapose.errors.SceneError` listing them all.

Choices where the conventions are silent:

- ``format_version`` (= 1), ``fps`` (> 0), ``up`` and ``calibration`` are
  required; ``name`` defaults to the folder's name; ``size_policy`` to
  ``"error"``.
- ``init.json`` is optional here (``Scene.init`` None, the init frame is then
  the first frame); ``stratapose track`` refuses without it. At least one
  ``[[people]]`` entry is required. Extra keys of a person in a frame object (``params``,
  ``confidence``, ``lost`` of a tracker line) are allowed; unknown joint
  names and people not in ``[[people]]`` are problems.
- ``groundtruth.jsonl``: blank lines are skipped; two lines for one frame are
  a problem; frames outside the scene's frames are allowed.
- A video's frame count is the container's (``CAP_PROP_FRAME_COUNT``).
- Method ``masks`` needs a mask of every camera and scene frame: from
  ``[masks]`` when given, else ``masks/<camera>/<frame:06d>.png``;
  ``background`` needs one ``backgrounds/<camera>.<suffix>`` per camera (png, jpg, jpeg,
  bmp, tif, tiff) at its size; ``median`` at least 3 frames; another method must be a
  registered segmenter plugin; ``[segmentation.mattes]`` must name cameras of the scene and
  ``mattes/<camera>.png`` be readable at the camera's size.
- Where frames and masks are (``[files]``, ``[masks]``, ``[sync]``, patterns):
  :mod:`stratapose.scene.discovery` and :mod:`stratapose.scene.patterns`.
"""

from __future__ import annotations

import logging
import math
import re
import tomllib
from pathlib import Path
from typing import Any

from stratapose.body.person import Person, load_person
from stratapose.cameras.calibration.common import UNITS as CALIBRATION_UNITS
from stratapose.cameras.calibration.load import FORMATS as CALIBRATION_FORMATS, load_calibration
from stratapose.cameras.rig import CameraRig
from stratapose.errors import CalibrationError, InputError, PersonFileError, PluginError, SceneError
from stratapose.scene.frame_objects import _frame_objects, _is_number, _read_json, check_frame_object
from stratapose.scene.model import Scene, ScenePerson
from stratapose.scene.segmentation.settings import parse_segmentation
from stratapose.scene.discovery import (camera_sources, check_default_masks, check_masks, file_table,
                                        mask_sources, parse_sync, scene_frames)
from stratapose.scene.patterns import resolve_source
from stratapose.scene.sources import SIZE_POLICIES, discover_source, frame_ranges

log = logging.getLogger(__name__)

__all__ = ["load_scene", "UP_AXES", "SCENE_KEYS", "FORMAT_VERSION"]

FORMAT_VERSION = 1
UP_AXES = ("+x", "-x", "+y", "-y", "+z", "-z")
SCENE_KEYS = ("format_version", "name", "fps", "up", "calibration", "calibration_format", "calibration_units",
              "cameras", "frames", "size_policy", "files", "masks", "sync", "segmentation", "people")
PERSON_ID = re.compile(r"^[A-Za-z0-9_-]+$")


def _load_person(path: Path, person_id: str, where: str, problems: list[str]) -> Person | None:
    try:
        person = load_person(path)
    except PersonFileError as exc:
        problems.append(str(exc))
        return None
    got = getattr(person, "id", person_id)
    if got != person_id:
        problems.append(f"{path}: id: {got!r} differs from the scene's id {person_id!r} ({where})")
    return person


def _people(cfg: dict, folder: Path, where: str, problems: list[str]) -> list[ScenePerson]:
    entries = cfg.get("people")
    if entries is None:
        problems.append(f"{where}: people: a scene needs at least one [[people]] entry (id, model)")
        return []
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries) or not entries:
        problems.append(f"{where}: people: expected [[people]] tables with id and model, got {entries!r}")
        return []
    out: list[ScenePerson] = []
    seen: set[str] = set()
    for i, entry in enumerate(entries):
        key = f"{where}: people[{i}]"
        for k in entry:
            if k not in ("id", "model"):
                problems.append(f"{key}.{k}: unknown key (known: id, model)")
        pid, model = entry.get("id"), entry.get("model")
        ok = True
        if not isinstance(pid, str) or not PERSON_ID.match(pid):
            problems.append(f"{key}.id: expected a name matching ^[A-Za-z0-9_-]+$, got {pid!r}")
            ok = False
        elif pid in seen:
            problems.append(f"{key}.id: {pid!r} appears twice")
            ok = False
        if not isinstance(model, str):
            problems.append(f"{key}.model: expected a path relative to the scene folder, got {model!r}")
            continue
        path = folder / model
        if not path.is_file():
            problems.append(f"{path}: missing: model file of person {pid!r} ({key}.model)")
            continue
        if ok:
            seen.add(pid)
            person = _load_person(path, pid, f"{key}.id", problems)
            if person is not None:
                out.append(ScenePerson(pid, path, person))
    return out


def _rig(cfg: dict, folder: Path, where: str, problems: list[str]) -> tuple[CameraRig | None, list[str]]:
    """The rig selected by ``cameras``, and the names of every camera of the calibration in its order."""
    calib = cfg.get("calibration")
    if isinstance(calib, str):
        paths = [folder / calib]
    elif isinstance(calib, list) and calib and all(isinstance(p, str) for p in calib):
        paths = [folder / p for p in calib]
    else:
        problems.append(f"{where}: calibration: expected a path or a list of paths relative to the "
                        f"scene folder, got {calib!r}")
        return None, []
    fmt = cfg.get("calibration_format")
    if fmt is not None and fmt not in CALIBRATION_FORMATS:
        problems.append(f"{where}: calibration_format: expected one of {' | '.join(CALIBRATION_FORMATS)}, "
                        f"got {fmt!r}")
        fmt = None
    units = cfg.get("calibration_units")
    if units is not None and units not in CALIBRATION_UNITS:
        problems.append(f"{where}: calibration_units: expected one of {' | '.join(CALIBRATION_UNITS)}, got {units!r}")
        units = None
    missing = [p for p in paths if not p.is_file()]
    for p in missing:
        problems.append(f"{p}: missing: calibration file named in {where}")
    if missing:
        return None, []

    asked: list[str] = []

    def image_size(camera: str) -> tuple[int, int] | None:
        """The size of the camera's first image, for calibrations that do not state it (the
        reader asks in calibration order, which gives the camera's index for patterns)."""
        if camera not in asked:
            asked.append(camera)
        files = cfg.get("files") if isinstance(cfg.get("files"), dict) else {}
        value = files.get(camera, files.get("*"))
        if isinstance(value, str):
            src, _ = resolve_source(folder, camera, asked.index(camera), value, where)
        else:
            src, _ = discover_source(folder, camera, None, where)
        return src.size if src is not None else None

    try:
        rig = load_calibration(paths if len(paths) > 1 else paths[0], fmt, size=image_size, units=units)
    except CalibrationError as exc:
        problems.append(str(exc))
        return None, []
    all_names = list(rig.names)
    cams = cfg.get("cameras")
    if cams is None:
        return rig, all_names
    if not isinstance(cams, list) or not cams or not all(isinstance(c, str) for c in cams):
        problems.append(f"{where}: cameras: expected a non-empty list of camera names, got {cams!r}")
        return rig, all_names
    names = []
    for c in cams:
        if c not in rig.names:
            problems.append(f"{where}: cameras: {c!r} is not in {', '.join(map(str, paths))} "
                            f"(cameras there: {', '.join(rig.names)})")
        elif c in names:
            problems.append(f"{where}: cameras: {c!r} appears twice")
        else:
            names.append(c)
    return (rig.select(names) if names else rig), all_names


def _top_level(cfg: dict, folder: Path, where: str, problems: list[str]) -> dict[str, Any]:
    for key in cfg:
        if key not in SCENE_KEYS:
            problems.append(f"{where}: {key}: unknown key (known: {', '.join(SCENE_KEYS)})")
    out: dict[str, Any] = {}
    version = cfg.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        problems.append(f"{where}: format_version: expected {FORMAT_VERSION}, got {version!r}")
    name = cfg.get("name", folder.resolve().name)
    if not isinstance(name, str):
        problems.append(f"{where}: name: expected a string, got {name!r}")
    out["name"] = str(name)
    fps = cfg.get("fps")
    if not _is_number(fps) or not math.isfinite(fps) or fps <= 0:
        problems.append(f"{where}: fps: expected a positive number, got {fps!r}")
        fps = 0.0
    out["fps"] = float(fps)
    up = cfg.get("up")
    if up not in UP_AXES:
        problems.append(f"{where}: up: expected one of {' '.join(UP_AXES)}, got {up!r}")
    out["up"] = up
    policy = cfg.get("size_policy", "error")
    if policy not in SIZE_POLICIES:
        problems.append(f"{where}: size_policy: expected \"error\" or \"pad\", got {policy!r}")
        policy = "error"
    out["size_policy"] = policy
    out["files"] = file_table(cfg, "files", where, problems)
    out["masks"] = file_table(cfg, "masks", where, problems)
    return out


def _segmentation_checks(folder: Path, rig: CameraRig, seg, frames, where: str) -> list[str]:
    """Problems of the ``[segmentation]`` method's inputs and of the garbage mattes."""
    from stratapose.scene.segmentation.background import plate_files, read_plate
    from stratapose.scene.segmentation.mattes import check_mattes
    from stratapose.scene.segmentation.settings import METHODS

    problems = check_mattes(folder, rig, seg.mattes, where)
    if seg.method == "background":
        for cam in rig:
            if not plate_files(folder, cam.name):
                problems.append(f"{folder / 'backgrounds' / (cam.name + '.png')}: missing: segmentation method "
                                f"'background' needs a clean plate per camera (backgrounds/<camera>.<png|jpg|"
                                f"jpeg|bmp|tif|tiff>)")
                continue
            try:
                read_plate(folder, cam.name, (cam.size[1], cam.size[0]))
            except InputError as exc:
                problems.append(str(exc))
    elif seg.method == "median" and frames is not None and len(frames) < 3:
        problems.append(f"{where}.method: 'median' builds the plate from the take's frames and needs at least 3, "
                        f"the scene has {len(frames)}")
    elif seg.method not in METHODS:
        from stratapose.plugin.registry import load_registry

        try:
            load_registry().segmenter(seg.method)
        except PluginError as exc:
            problems.append(f"{where}.method: {exc}")
    return problems


def _warn_silent_cases(folder: Path, cfg: dict, all_names: list[str], sources: dict, frames) -> None:
    """Warnings for what a scene accepts but a user probably did not mean: a camera folder or
    video the calibration does not name, and cameras whose frames end at different places (the
    tail of the longer ones, a short video's missing end, is not tracked)."""
    known = set(all_names)
    for sub, kind in (("images", "folder"), ("videos", "video")):
        d = folder / sub
        if d.is_dir() and cfg.get("files") is None:
            for p in sorted(d.iterdir()):
                name = p.name if p.is_dir() else p.stem
                if (p.is_dir() if kind == "folder" else p.is_file()) and name not in known:
                    log.warning("%s: camera %s %r is not in the calibration (cameras: %s); ignored", p, kind,
                                name, ", ".join(all_names))
    if len(sources) > 1 and frames is not None and cfg.get("frames") is None:
        ends = {name: (frame_ranges(src.scene_frames), len(src.scene_frames)) for name, src in sources.items()}
        counts = {n for _, n in ends.values()}
        if len(counts) > 1:
            log.warning("%s: cameras have different frame counts (%s): only the %d frames present in every "
                        "camera are used (%s)", folder, "; ".join(f"{k}: {n} ({r})" for k, (r, n) in ends.items()),
                        len(frames), frame_ranges(frames))


def load_scene(folder: str | Path, truth: bool = True) -> Scene:
    """Read and validate a scene folder.

    Parameters
    ----------
    folder
        The scene folder.
    truth
        Validate ``groundtruth.jsonl`` too (False for the tracker, which never opens it:
        then ``groundtruth_path`` is None).

    Raises
    ------
    SceneError
        listing every problem found, each with its path (file and key or line).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise SceneError([f"{folder}: scene folder does not exist"])
    toml_path = folder / "scene.toml"
    where = str(toml_path)
    if not toml_path.is_file():
        raise SceneError([f"{toml_path}: missing (a scene folder needs scene.toml)"])
    try:
        cfg = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError([f"{toml_path}: invalid TOML: {exc}"]) from None
    problems: list[str] = []
    top = _top_level(cfg, folder, where, problems)
    rig, all_names = _rig(cfg, folder, where, problems)
    people = _people(cfg, folder, where, problems)
    masks_given = top["masks"] is not None
    default_method = "masks" if masks_given or (folder / "masks").is_dir() else "chroma"
    seg, found = parse_segmentation(cfg.get("segmentation"), f"{where}: segmentation", default_method)
    problems += found

    sources: dict = {}
    padded: list[str] = []
    masks: dict = {}
    if rig is None:
        # no usable calibration: still look for the frames of the cameras the scene names
        names = cfg.get("cameras") if isinstance(cfg.get("cameras"), list) else []
        for name in names:
            if isinstance(name, str) and name not in (top["files"] or {}):
                problems.extend(discover_source(folder, name, None, where)[1])
    else:
        sync = parse_sync(cfg, all_names, where, problems)
        sources, padded = camera_sources(folder, rig, all_names, top["files"], sync, top["size_policy"],
                                         where, problems)
        if masks_given:
            masks = mask_sources(folder, rig, all_names, top["masks"], sync, where, problems)
    complete = rig is not None and len(sources) == len(rig)
    frames = scene_frames(cfg, sources if complete else {}, where, problems)
    if rig is not None and frames is not None and seg.method == "masks":
        if masks_given:
            check_masks(rig, masks, frames, top["size_policy"], where, top["masks"], problems)
        else:
            check_default_masks(folder, rig, frames, top["size_policy"], problems)
    if rig is not None:
        problems += _segmentation_checks(folder, rig, seg, frames, f"{where}: segmentation")

    init = None
    init_path = folder / "init.json"
    # cross-check the people of init.json / groundtruth.jsonl only when every [[people]] id is valid
    entries = cfg.get("people") if isinstance(cfg.get("people"), list) else []
    ids = [e.get("id") if isinstance(e, dict) else None for e in entries]
    ids = ids if ids and all(isinstance(i, str) and PERSON_ID.match(i) for i in ids) else None
    if init_path.is_file():
        init = _read_json(init_path, problems)
        if init is not None:
            found = check_frame_object(init, str(init_path), ids, complete=True)
            problems += found
            f = init.get("frame") if isinstance(init, dict) else None
            if not found and frames is not None and f not in frames:
                problems.append(f"{init_path}: frame: {f} is not one of the scene's frames "
                                f"{frame_ranges(frames)}")
    gt_path = folder / "groundtruth.jsonl"
    has_truth = truth and gt_path.is_file()
    if has_truth:
        _frame_objects(gt_path, ids, problems)

    if problems:
        raise SceneError(problems)
    _warn_silent_cases(folder, cfg, all_names, sources, frames)
    if padded:
        log.warning("%s: images smaller than the calibration are padded at the right/bottom "
                    "(size_policy = \"pad\") for cameras: %s", folder, ", ".join(padded))
    return Scene(
        folder=folder, config=cfg, name=top["name"], fps=top["fps"], up=top["up"], rig=rig,
        people=tuple(people), frames=frames, sources=sources, segmentation=seg,
        size_policy=top["size_policy"], init=init, groundtruth_path=gt_path if has_truth else None,
        padded_cameras=tuple(padded), mask_sources=masks,
    )
