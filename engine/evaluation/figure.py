"""The figure of a tracker run (``stratapose plot``, ``stratapose evaluate --plot``).

One block per person (in the scene's order, else the order of ``poses.jsonl``), under a
header in the person's colour, holding four panels over the run's frames:

- ``position``: the pelvis's world x, y and z (m);
- ``height``: the height of the head, the wrists and the ankles along the scene's up axis (m);
- ``confidence``: the confidence of every part of the body model (its best fitness), with the
  tracker's flag threshold (run.json's ``lost_fitness``) dashed, the frames where a part is
  flagged shaded and each flagged part marked on its line;
- ``error`` (with a truth): the mean joint error per frame in mm, with the 150 mm threshold
  dashed and the frames where a part is lost (judged from the truth) marked. As in
  ``stratapose evaluate``: the init frame is left out, missing truth joints are skipped.

Frames where the tracker reports the person absent are shaded grey and break the lines.
Drawn with OpenCV (:mod:`stratapose.evaluation.plot`), no matplotlib.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stratapose.body.layout import JOINT_INDEX, JOINTS
from stratapose.errors import InputError
from stratapose.evaluation.plot import BACKGROUND, Panel, PanelArea, Series, draw_panel, nice_step, write_png
from stratapose.render.style import person_colour
from stratapose.render.tracked import TrackedRun, poses_path_of, read_tracked, run_record

__all__ = ["Figure", "take_figure", "write_take_plot", "PANELS", "FIGURE_WIDTH", "PANEL_HEIGHT"]

#: Panel names of a person's block, left to right, top to bottom.
PANELS = ("position", "height", "confidence", "error")
FIGURE_WIDTH = 1600
PANEL_HEIGHT = 300
HEADER = 36
TITLE = 40
HEIGHT_JOINTS = ("head", "l_wrist", "r_wrist", "l_ankle", "r_ankle")


@dataclass(frozen=True)
class Figure:
    """The figure: ``image`` (H, W, 3) uint8 BGR, ``blocks`` person id -> (y0, y1) rows of the
    person's block, ``areas`` (person id, panel name) -> :class:`PanelArea`."""

    image: np.ndarray
    blocks: dict[str, tuple[int, int]]
    areas: dict[tuple[str, str], PanelArea]


def _spans(frames: np.ndarray, mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs ``(first, last)`` of consecutive frame numbers where ``mask`` holds."""
    out: list[tuple[int, int]] = []
    for f, m in zip(frames.tolist(), np.asarray(mask, bool).tolist()):
        if not m:
            continue
        if out and out[-1][1] == f - 1:
            out[-1] = (out[-1][0], f)
        else:
            out.append((f, f))
    return out


def _up(up: str | None) -> tuple[int, float, str]:
    if up is None or len(up) != 2 or up[1] not in "xyz":
        return 2, 1.0, "z (the scene's up axis is unknown)"
    return "xyz".index(up[1]), -1.0 if up[0] == "-" else 1.0, up


def person_errors(joints: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean joint error per frame (F,) in mm and whether a part is lost (truth) (F,), from
    tracked and true joints (F, 15, 3) (NaN: missing), as ``stratapose evaluate`` counts."""
    from stratapose.evaluation.metrics import LOST_MM, frame_errors_mm, joint_errors_mm, part_errors_mm

    err = joint_errors_mm(joints, truth)
    return frame_errors_mm(err), (part_errors_mm(err) > LOST_MM).any(axis=-1)


def take_figure(run: TrackedRun, truth: Mapping[int, Mapping] | None = None, up: str | None = None,
                init_frame: int | None = None, lost_fitness: float | None = None, width: int = FIGURE_WIDTH,
                title: str | None = None, order: Sequence[str] | None = None) -> Figure:
    """Draw the figure of a run.

    Parameters
    ----------
    run : the run (:func:`stratapose.render.tracked.read_tracked`).
    truth : frame -> frame object of the truth (None: no error panel content).
    up : the scene's up axis (``"+z"``...), for the heights.
    init_frame : left out of the error (as ``evaluate`` does).
    lost_fitness : the tracker's flag threshold, drawn on the confidence panels.
    width : figure width in pixels (>= 800).
    title : the figure's title.
    order : person ids in colour order (the scene's), default the run's order.
    """
    from stratapose.evaluation.metrics import LOST_MM
    from stratapose.scene.frame_objects import joints_array

    if width < 800:
        raise InputError(f"--width must be at least 800 pixels, got {width}")
    ids = [p.id for p in run.people]
    order = list(order) if order is not None else ids
    people = [run.person(pid) for pid in order if pid in ids]
    frames = run.frames
    x_range = (float(frames.min()), float(frames.max()))
    block_h = HEADER + 2 * PANEL_HEIGHT
    img = np.full((TITLE + block_h * len(people) + 8, width, 3), BACKGROUND, np.uint8)
    if title:
        cv2.putText(img, title, (12, 27), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 1, cv2.LINE_AA)
    axis, sign, up_text = _up(up)
    half = width // 2
    blocks, areas = {}, {}
    for b, person in enumerate(people):
        top = TITLE + b * block_h
        colour = person_colour(order.index(person.id))
        absent = _spans(frames, ~person.present)
        flagged_any = person.flagged.any(axis=1)
        n_flag = int(person.flagged.sum())
        err = err_mask = None
        if truth is not None:
            true = np.stack([joints_array(truth[f], person.id) if f in truth else np.full((len(JOINTS), 3), np.nan)
                             for f in frames.tolist()])
            err, err_mask = person_errors(person.joints, true)
            if init_frame is not None:
                err = np.where(frames == init_frame, np.nan, err)
            err_mask &= np.isfinite(err)
        mean = float(np.nanmean(err)) if err is not None and np.isfinite(err).any() else None
        head = (f"{person.id}: {int(person.present.sum())} of {frames.size} frames tracked, "
                f"{n_flag} part-frames flagged" + (f", mean joint error {mean:.1f} mm" if mean is not None else ""))
        cv2.rectangle(img, (12, top + 8), (40, top + 28), colour, -1)
        cv2.rectangle(img, (12, top + 8), (40, top + 28), (0, 0, 0), 1)
        cv2.putText(img, head, (50, top + 25), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.line(img, (0, top + 2), (width, top + 2), (190, 190, 190), 1)
        pelvis = person.joints[:, JOINT_INDEX["pelvis"]]
        panels = {
            "position": Panel([Series(f"pelvis {c}", frames, pelvis[:, i]) for i, c in enumerate("xyz")],
                              "pelvis position", y_label="m", grey_spans=absent, grey_spans_label="absent",
                              x_range=x_range, y_range=_range(pelvis)),
            "height": Panel([Series(j, frames, sign * person.joints[:, JOINT_INDEX[j], axis]) for j in HEIGHT_JOINTS],
                            f"height along {up_text}", y_label="m", grey_spans=absent, grey_spans_label="absent",
                            x_range=x_range, y_range=_range(sign * person.joints[:, [JOINT_INDEX[j] for j in
                                                                                    HEIGHT_JOINTS], axis])),
            "confidence": Panel([Series(part, frames, person.confidence[:, k], person.flagged[:, k])
                                 for k, part in enumerate(person.parts)],
                                "confidence per part", y_label="best fitness", y_range=(0.0, 1.0),
                                threshold=lost_fitness, threshold_label=f"flag threshold {lost_fitness:g}"
                                if lost_fitness is not None else "",
                                spans=_spans(frames, flagged_any), spans_label="a part flagged",
                                grey_spans=absent, grey_spans_label="absent", marks_label="flagged",
                                x_range=x_range),
            "error": (Panel([Series("mean joint error", frames, err, err_mask, colour=(180, 119, 31))],
                            "error against the truth", y_label="mm", threshold=LOST_MM,
                            threshold_label=f"lost threshold ({LOST_MM:g} mm)", marks_label="a part lost (truth)",
                            grey_spans=absent, grey_spans_label="absent", x_range=x_range)
                      if err is not None else
                      Panel([], "error against the truth", y_label="mm", x_range=x_range,
                            note="no ground truth (give SCENE with a groundtruth.jsonl, or --truth)")),
        }
        for k, name in enumerate(PANELS):
            r, c = divmod(k, 2)
            rect = (c * half, top + HEADER + r * PANEL_HEIGHT, half if c == 0 else width - half, PANEL_HEIGHT)
            areas[(person.id, name)] = draw_panel(img, rect, panels[name])
        blocks[person.id] = (top, top + block_h)
    return Figure(img, blocks, areas)


def _range(values: np.ndarray) -> tuple[float, float] | None:
    """A y range around finite ``values`` with a little room (None: let the panel choose)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    lo, hi = float(v.min()), float(v.max())
    pad = max(0.05 * (hi - lo), 0.05)
    step = nice_step(hi - lo + 2 * pad, 5)
    return math.floor((lo - pad) / step) * step, math.ceil((hi + pad) / step) * step


def _scene_up(record: Mapping) -> str | None:
    """The up axis of the scene run.json names, when its scene.toml can be read."""
    folder = record.get("scene")
    if not isinstance(folder, str):
        return None
    try:
        up = tomllib.loads((Path(folder) / "scene.toml").read_text(encoding="utf-8")).get("up")
    except (OSError, ValueError):
        return None
    return up if isinstance(up, str) else None


def write_take_plot(out: str | Path, output: str | Path, scene=None, truth: str | Path | None = None,
                    width: int = FIGURE_WIDTH, init_frame: int | None = None) -> Figure:
    """The figure of ``OUT/poses.jsonl`` written as PNG to ``output``.

    Parameters
    ----------
    out : the tracker output folder.
    output : the PNG file (its folder must exist).
    scene : the scene folder or Scene that was tracked (its people, up axis, init frame and
        ``groundtruth.jsonl``); None: the ids and parts from poses.jsonl and run.json.
    truth : a truth jsonl instead of the scene's ``groundtruth.jsonl``.
    width : figure width in pixels.
    init_frame : the frame left out of the error (default the scene's init frame; none without
        a scene).
    """
    from stratapose.evaluation.show import run_body_models
    from stratapose.scene.frame_objects import read_frame_objects
    from stratapose.scene.load import load_scene

    path = poses_path_of(out)
    output = Path(output)
    if output.suffix.lower() != ".png":
        raise InputError(f"-o {output}: the plot is written as .png, got {output.suffix or 'no suffix'!r}")
    if not output.parent.is_dir():
        raise InputError(f"-o {output}: cannot write the plot: folder {output.parent} does not exist")
    record = run_record(path)
    if scene is not None and not hasattr(scene, "rig"):
        scene = load_scene(scene)
    if truth is not None:
        truth_path = Path(truth)
        if not truth_path.is_file():
            raise InputError(f"--truth {truth_path}: truth file does not exist")
    else:
        truth_path = scene.groundtruth_path if scene is not None else None
    if scene is not None:
        bodies = run_body_models(path, {p.id: p.person for p in scene.people})
        run = read_tracked(path, scene.person_ids, bodies)
        ids, up, init = list(scene.person_ids), scene.up, scene.init_frame
    else:
        run = read_tracked(path)
        ids, up, init = None, _scene_up(record), None
    init = init_frame if init_frame is not None else init
    truth_objects = None
    if truth_path is not None:
        truth_objects = {o["frame"]: o for o in read_frame_objects(truth_path, ids)}
    lost = record.get("config", {}).get("tracker", {}).get("lost_fitness") if isinstance(record.get("config"),
                                                                                          dict) else None
    lost = float(lost) if isinstance(lost, (int, float)) and not isinstance(lost, bool) else None
    title = f"{path.parent.name}: {path}" + (f" against {truth_path}" if truth_path is not None else "")
    fig = take_figure(run, truth_objects, up, init, lost, width, title, ids)
    write_png(fig.image, output)
    return fig
