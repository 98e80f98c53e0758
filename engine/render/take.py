"""Rendering a tracked take as video (``stratapose render``).

The footage of each chosen camera is decoded through the scene's frame reader (so ``[files]``
patterns, ``[sync]`` offsets and the size policy apply), and every person the tracker reports
(not ``"absent"``) is drawn in their colour: the model outline of the tracked parameters, the
tracked skeleton, the flagged parts in red, the person's id above the head; each picture
carries the camera name and frame number, and per person the mean of the parts' confidence
and the flagged parts. One video per camera (``{camera}`` in the file name) or one mosaic of
all the chosen cameras; ``crop`` follows the people (:mod:`stratapose.render.views`).

Frames: the run's frames (those of ``poses.jsonl`` that are scene frames), or every scene
frame in ``A:B`` (inclusive); a chosen frame without a line is shown as "not tracked".
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError
from stratapose.render.overlay import ModelOutline, draw_label, draw_outline, draw_skeleton, project
from stratapose.render.style import BACKGROUND, FLAGGED_COLOUR, Style, person_colour, text_box
from stratapose.render.tracked import TrackedRun, poses_path_of, read_tracked
from stratapose.render.video import VIDEO_SUFFIXES, VideoWriter, pick_codec, require_av
from stratapose.render.views import View, crop_windows, fit_view, grid, person_box, warp, window_view

__all__ = ["render_take", "RenderResult", "output_paths", "choose_cameras", "choose_frames", "MOSAIC_MAX_WIDTH"]

#: A mosaic without ``size`` is at most this wide (tiles at the cameras' size when they fit).
MOSAIC_MAX_WIDTH = 2000


@dataclass
class RenderResult:
    """What a render wrote: ``paths`` (camera name, or ``"mosaic"``, -> file), ``frames``
    (scene frame numbers, in order), ``size`` (w, h) of the videos, the ``codec`` and whether
    it is H.264, and ``timings_s`` (decode: waiting for frames; draw; encode)."""

    paths: dict[str, Path]
    frames: list[int]
    size: tuple[int, int]
    codec: str
    h264: bool
    timings_s: dict[str, float] = field(default_factory=dict)


def choose_cameras(scene, cameras: Sequence[str] | None) -> list[str]:
    """The cameras to render, in the order given (default: the rig's)."""
    names = list(scene.rig.names)
    if not cameras:
        return names
    chosen = []
    for c in cameras:
        for name in (x.strip() for x in c.split(",")):
            if not name:
                continue
            if name not in names:
                raise InputError(f"--cameras: {name!r} is not a camera of the scene {scene.folder} "
                                 f"(cameras: {', '.join(names)})")
            if name not in chosen:
                chosen.append(name)
    if not chosen:
        raise InputError("--cameras: no camera named")
    return chosen


def choose_frames(scene, run: TrackedRun, text: str | None) -> list[int]:
    """The scene frames to render (see the module docstring)."""
    from stratapose.scene.sources import frame_ranges

    scene_frames = list(scene.frames)
    if text is None:
        chosen = [int(f) for f in run.frames if int(f) in set(scene_frames)]
        if not chosen:
            raise InputError(f"{run.path}: none of its frames ({frame_ranges(run.frames)}) is a frame of the scene "
                             f"{scene.folder} ({frame_ranges(scene_frames)}): is it the scene that was tracked?")
        return chosen
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--frames must be A:B (inclusive scene frame numbers), got {text!r}") from None
    if b < a:
        raise InputError(f"--frames {text}: the last frame {b} is before the first {a}")
    chosen = [f for f in scene_frames if a <= f <= b]
    if not chosen:
        raise InputError(f"--frames {text}: no scene frame in {a}..{b} (the scene's frames: "
                         f"{frame_ranges(scene_frames)})")
    return chosen


def output_paths(output: str | Path, cameras: Sequence[str], mosaic: bool) -> dict[str, Path]:
    """The file of each video: ``{camera}`` in ``output`` filled per camera; a mosaic (or a
    single camera) may do without it."""
    text = str(output)
    suffix = Path(text).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError(f"-o {text}: a video is written as {' / '.join(VIDEO_SUFFIXES)}, got "
                         f"{suffix or 'no suffix'!r}")
    has = "{camera}" in text
    if mosaic:
        if has:
            raise InputError(f"-o {text}: --mosaic writes one video of all cameras; remove {{camera}} from the name")
        return {"mosaic": Path(text)}
    if len(cameras) > 1 and not has:
        raise InputError(f"-o {text}: {len(cameras)} cameras ({', '.join(cameras)}) give one video each: put "
                         f"{{camera}} in the file name (e.g. render/{{camera}}.mp4), choose one camera with "
                         f"--cameras, or use --mosaic")
    return {c: Path(text.replace("{camera}", c)) for c in cameras}


def _check_size(size: tuple[int, int] | None) -> None:
    if size is not None and (size[0] % 2 or size[1] % 2):
        raise InputError(f"--size {size[0]}x{size[1]}: width and height must be even (H.264 video needs it)")


def _even(size: tuple[int, int]) -> tuple[int, int]:
    return max(2, size[0] - size[0] % 2), max(2, size[1] - size[1] % 2)


class _People:
    """What is drawn of each person per frame: tracked joints, model outline points, flags."""

    def __init__(self, scene, run: TrackedRun, bodies: dict) -> None:
        self.ids = [p.id for p in scene.people]
        self.run = run
        self.tracked = {p.id: p for p in run.people}
        self.outlines = {pid: ModelOutline(body) for pid, body in bodies.items()}
        self.colours = {pid: person_colour(i) for i, pid in enumerate(self.ids)}

    def at(self, frame: int) -> list[dict]:
        """Per person present at ``frame``: id, joints (15, 3), outline points (M, 3) or None,
        flagged parts, mean confidence."""
        k = self.run.index(frame)
        out = []
        if k is None:
            return out
        for pid in self.ids:
            tp = self.tracked.get(pid)
            if tp is None or not tp.present[k]:
                continue
            params = tp.params[k]
            pts = None
            if params.size and np.isfinite(params).all():
                pts = self.outlines[pid].posed(params[None])[0]
            conf = tp.confidence[k]
            out.append({"id": pid, "joints": tp.joints[k], "points": pts,
                        "flagged": [p for p, f in zip(tp.parts, tp.flagged[k]) if f],
                        "confidence": float(np.nanmean(conf)) if np.isfinite(conf).any() else None})
        return out

    def joints_at(self, frame: int) -> list[np.ndarray]:
        """The tracked joints (15, 3) of every person present at ``frame`` (for crop windows)."""
        k = self.run.index(frame)
        if k is None:
            return []
        return [self.tracked[pid].joints[k] for pid in self.ids if pid in self.tracked and self.tracked[pid].present[k]]

    def absent(self, frame: int) -> list[str]:
        k = self.run.index(frame)
        if k is None:
            return []
        return [pid for pid in self.ids if pid in self.tracked and not self.tracked[pid].present[k]]


def _draw_picture(tile: np.ndarray, camera, view: View, people: list[dict], model: _People, style: Style) -> None:
    for p in people:
        colour = model.colours[p["id"]]
        if p["points"] is not None:
            uv, ok = project(camera, p["points"], view)
            draw_outline(tile, model.outlines[p["id"]], uv, ok, colour, p["flagged"], style)
    for p in people:
        colour = model.colours[p["id"]]
        uv, ok = project(camera, p["joints"], view)
        draw_skeleton(tile, uv, ok, colour, style)
        draw_label(tile, p["id"], uv, ok, colour, style)


def h_line(style: Style) -> int:
    """Height of one line of :func:`text_box` text at the style's size."""
    (_, th), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, style.font, 1)
    return th + base + 5


def _draw_info(tile: np.ndarray, frame: int, people: list[dict], absent: list[str], tracked: bool,
               model: _People, style: Style) -> None:
    """Frame number, then per person the mean confidence and the flagged parts."""
    y = 3 + text_box(tile, f"frame {frame}" + ("" if tracked else " (not tracked)"), (4, 3), size=style.font)
    for p in people:
        conf = "-" if p["confidence"] is None else f"{p['confidence']:.2f}"
        text = f"{p['id']}  confidence {conf}"
        y += text_box(tile, text, (4, y), model.colours[p["id"]], size=style.font)
        if p["flagged"]:
            (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, style.font, 1)
            flag = "flagged: " + ", ".join(p["flagged"])
            (fw, _), _ = cv2.getTextSize(flag, cv2.FONT_HERSHEY_SIMPLEX, style.font, 1)
            if 4 + tw + 10 + fw + 4 <= tile.shape[1] * 0.8:    # beside the confidence, else below it
                text_box(tile, flag, (4 + tw + 10, y - h_line(style)), FLAGGED_COLOUR, size=style.font)
            else:
                y += text_box(tile, flag, (4 + 12, y), FLAGGED_COLOUR, size=style.font)
    for pid in absent:
        y += text_box(tile, f"{pid}  absent", (4, y), (160, 160, 160), size=style.font)


def _draw_name(tile: np.ndarray, name: str, style: Style) -> None:
    """The camera's name in the top-right corner."""
    (tw, _), _ = cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, style.font, 1)
    text_box(tile, name, (tile.shape[1] - tw - 6, 3), size=style.font)


def render_take(out: str | Path, scene, output: str | Path, cameras: Sequence[str] | None = None,
                frames: str | None = None, mosaic: bool = False, crop: bool = False,
                size: tuple[int, int] | None = None, progress: bool = False,
                log: Callable[[str], None] | None = None) -> RenderResult:
    """Render a tracker run over its scene's footage as video.

    Parameters
    ----------
    out : the tracker output folder (its ``poses.jsonl``; ``run.json`` names the body models).
    scene : a scene folder or a loaded Scene (the one that was tracked).
    output : the video file; ``{camera}`` is replaced by each camera's name.
    cameras : camera names (each may be a comma-separated list; default every camera).
    frames : ``"A:B"``, inclusive scene frame numbers (default: the run's frames).
    mosaic : one video of all chosen cameras in a grid.
    crop : follow the people (a smoothed window per camera) instead of the whole image.
    size : (w, h), even: each video's size (a mosaic's whole size). Default: the camera's
        size; a mosaic's tiles at the cameras' size, scaled down to keep the mosaic at most
        :data:`MOSAIC_MAX_WIDTH` wide.
    progress : a progress bar on a terminal.
    log : where notes go (e.g. the codec fallback warning).

    Returns
    -------
    RenderResult

    Raises
    ------
    InputError
        (exit code 2) for every bad input, naming the flag or file; nothing is renamed over an
        existing file unless every video was written completely.
    """
    from stratapose.evaluation.show import run_body_models
    from stratapose.scene.load import load_scene
    from stratapose.scene.reader import FrameReader

    log = log or (lambda m: print(m, file=sys.stderr))
    if not hasattr(scene, "rig"):
        scene = load_scene(scene)
    poses_path = poses_path_of(out)
    chosen = choose_cameras(scene, cameras)
    paths = output_paths(output, chosen, mosaic)
    _check_size(size)
    av = require_av()
    codec, h264 = pick_codec(av)
    if not h264:
        log(f"warning: this FFmpeg build has no H.264 encoder; writing {codec} video instead")
    persons = {p.id: p.person for p in scene.people}
    bodies = run_body_models(poses_path, persons)
    run = read_tracked(poses_path, scene.person_ids, bodies)
    todo = choose_frames(scene, run, frames)
    model = _People(scene, run, bodies)
    cams = [scene.rig[c] for c in chosen]

    if mosaic:
        layout = grid([c.size for c in cams], max_width=None if size else MOSAIC_MAX_WIDTH, size=size, even=True)
        pic_size, tile_size = layout.size, layout.tile
    else:
        pic_size = size or _even(tuple(cams[0].size))
        tile_size = pic_size
    for p in paths.values():
        p.parent.mkdir(parents=True, exist_ok=True)

    # views: fixed, or per frame following the people
    views: list[list[View]] = []
    styles: list[Style] = []
    seen = [p for p in run.people if p.present.any()]
    n_lines = 1 + len(seen) + sum(bool(p.flagged.any()) for p in seen)   # frame; confidence, flagged per person
    for i, cam in enumerate(cams):
        tsize = tile_size if mosaic else (size or _even(tuple(cam.size)))
        styles.append(Style(tsize[1]))
        room = min(0.35, n_lines * h_line(styles[-1]) / tsize[1]) if (i == 0 or not mosaic) else 0.0
        fixed = fit_view(cam.size, tsize)
        if not crop:
            views.append([fixed] * len(todo))
            continue
        boxes = []
        for f in todo:
            joints = model.joints_at(f)
            boxes.append(person_box(cam, np.concatenate(joints)) if joints else np.full(4, np.nan))
        win = crop_windows(np.array(boxes), cam.size, tsize[0] / tsize[1], scene.fps, top_room=room)
        views.append([fixed] * len(todo) if win is None
                     else [window_view((w[0], w[1]), w[2], tsize) for w in win])

    writers: dict[str, VideoWriter] = {}
    timings = {"decode": 0.0, "draw": 0.0, "encode": 0.0}
    bar = None
    if progress and sys.stdout.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="frame", desc="rendering")
    try:
        for key, path in paths.items():
            wsize = pic_size if mosaic else (size or _even(tuple(scene.rig[key].size)))
            writers[key] = VideoWriter(path, wsize, scene.fps, codec)
        with FrameReader(scene) as reader, ThreadPoolExecutor(max_workers=1) as pool:
            def read(f):
                return [reader.read_camera(c, f) for c in chosen]

            pending = pool.submit(read, todo[0])
            canvas = np.full((pic_size[1], pic_size[0], 3), BACKGROUND, np.uint8) if mosaic else None
            for k, frame in enumerate(todo):
                t0 = time.perf_counter()
                images = pending.result()
                if k + 1 < len(todo):
                    pending = pool.submit(read, todo[k + 1])
                t1 = time.perf_counter()
                people = model.at(frame)
                absent = model.absent(frame)
                tracked = run.index(frame) is not None
                tiles = []
                for i, (cam, img) in enumerate(zip(cams, images)):
                    tile = warp(img, views[i][k])
                    _draw_picture(tile, cam, views[i][k], people, model, styles[i])
                    _draw_name(tile, cam.name, styles[i])
                    if i == 0 or not mosaic:    # a mosaic says it once, in its first tile
                        _draw_info(tile, frame, people, absent, tracked, model, styles[i])
                    tiles.append(tile)
                if mosaic:    # tiles cover the same places every frame: the gaps stay as filled
                    for i, tile in enumerate(tiles):
                        x, y = layout.origin(i)
                        canvas[y:y + tile.shape[0], x:x + tile.shape[1]] = tile
                t2 = time.perf_counter()
                if mosaic:
                    writers["mosaic"].write(canvas)
                else:
                    for cam, tile in zip(chosen, tiles):
                        writers[cam].write(tile)
                t3 = time.perf_counter()
                timings["decode"] += t1 - t0
                timings["draw"] += t2 - t1
                timings["encode"] += t3 - t2
                if bar is not None:
                    bar.update(1)
        t0 = time.perf_counter()
        written = {key: w.finish() for key, w in writers.items()}
        timings["encode"] += time.perf_counter() - t0
    except BaseException:
        for w in writers.values():
            w.abort()
        raise
    finally:
        if bar is not None:
            bar.close()
    wsize = pic_size if mosaic else (size or _even(tuple(cams[0].size)))
    return RenderResult(written, todo, wsize, codec, h264, timings)
