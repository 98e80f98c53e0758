"""`stratapose bench render`: how long rendering a take as video takes.

The fixture take is a ``synth`` scene (two people bumping, 5 cameras, 50 frames, 640x480 by
default) with a ``poses.jsonl`` made from its ground truth instead of tracking it (tracking
is not what is timed; the lines have the tracker's form: the body model's parameters fitted
to the true joints, the joints of those parameters, a confidence per part drawn from an
explicit random generator and the parts below 0.15 flagged). Each repeat runs
:func:`stratapose.render.take.render_take` on it from the scene folder to the finished file
(loading the scene and the run, decoding, drawing, encoding); the record gives the median
and spread of the wall time and the stages of the median run.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["RenderCase", "MOSAIC", "MOSAIC_CROP", "make_take", "run_render_bench", "format_records",
           "TARGET_S"]

#: The target for the mosaic case on the development machine (2 cores), seconds.
TARGET_S = 10.0
#: Parts whose drawn confidence is below this are flagged in the fixture.
FLAG_BELOW = 0.15


@dataclass(frozen=True)
class RenderCase:
    name: str
    people: int = 2
    cameras: int = 5
    frames: int = 50
    size: tuple[int, int] = (640, 480)
    mosaic: bool = True
    crop: bool = False


MOSAIC = RenderCase("mosaic")
MOSAIC_CROP = RenderCase("mosaic-crop", crop=True)


def make_take(case: RenderCase, folder: Path, seed: int) -> tuple[Path, Path]:
    """Synthesise the case's scene and write ``poses.jsonl`` from its truth; returns
    ``(scene folder, output folder)``."""
    from stratapose.body.models.paper22 import Paper22
    from stratapose.scene.frame_objects import joints_array
    from stratapose.scene.load import load_scene
    from stratapose.synth.names import default_motion
    from stratapose.synth.take import synthesise
    from stratapose.tracking.output import frame_line

    scene_dir = folder / f"{case.name}-{case.people}p-{case.cameras}c-{case.size[0]}x{case.size[1]}"
    synthesise(scene_dir, people=case.people, motion=default_motion(case.people), cameras=case.cameras,
               num_frames=case.frames, size=case.size, seed=seed, force=True)
    scene = load_scene(scene_dir)
    rng = np.random.default_rng(seed)
    bodies = {p.id: Paper22(p.person) for p in scene.people}
    out = folder / f"{case.name}-out"
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    for obj in scene.groundtruth():
        people = {}
        for pid, body in bodies.items():
            params = body.params_from_joints(joints_array(obj, pid)[None])[0]
            conf = rng.uniform(0.05, 0.6, len(body.layout.parts))
            people[pid] = {"joints": body.joints(params[None])[0], "params": params, "confidence": conf,
                           "lost": [p for p, c in zip(body.layout.parts, conf) if c < FLAG_BELOW]}
        lines.append(frame_line(obj["frame"], people))
    (out / "poses.jsonl").write_text("".join(lines))
    return scene_dir, out


def run_render_bench(cases: list[RenderCase], repeats: int = 3, seed: int = 0,
                     log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Time every case; one record per case (see the module docstring)."""
    from stratapose.render.take import render_take

    records = []
    with tempfile.TemporaryDirectory(prefix="stratapose-bench-render-") as tmp:
        for case in cases:
            log(f"{case.name}: synthesising {case.people} people, {case.cameras} cameras, {case.frames} frames "
                f"at {case.size[0]}x{case.size[1]} (not timed)")
            scene_dir, out = make_take(case, Path(tmp), seed)
            video = Path(tmp) / f"{case.name}.mp4"
            runs = []
            for r in range(repeats):
                t0 = time.perf_counter()
                result = render_take(out, scene_dir, video if case.mosaic else Path(tmp) / f"{case.name}-{{camera}}.mp4",
                                     mosaic=case.mosaic, crop=case.crop, progress=False, log=log)
                runs.append((time.perf_counter() - t0, result))
                log(f"{case.name}: run {r + 1}/{repeats}: {runs[-1][0]:.2f} s")
            seconds = sorted(s for s, _ in runs)
            median = statistics.median(seconds)
            mid = min(runs, key=lambda x: abs(x[0] - median))[1]
            q = statistics.quantiles(seconds, n=4) if len(seconds) > 1 else [seconds[0]] * 3
            records.append({
                "case": case.name, "people": case.people, "cameras": case.cameras, "frames": case.frames,
                "width": case.size[0], "height": case.size[1], "mosaic": case.mosaic, "crop": case.crop,
                "output_width": mid.size[0], "output_height": mid.size[1], "codec": mid.codec, "h264": mid.h264,
                "repeats": repeats, "median_s": median, "p25_s": q[0], "p75_s": q[2],
                "frames_per_s": case.frames / median,
                "stages_s": {k: round(v, 4) for k, v in mid.timings_s.items()},
                "target_s": TARGET_S if case.name == MOSAIC.name else None,
            })
    return records


def format_records(records: list[dict[str, Any]]) -> str:
    lines = []
    for r in records:
        lines.append(f"{r['case']}: {r['people']} people, {r['cameras']} cameras, {r['frames']} frames at "
                     f"{r['width']}x{r['height']} -> {r['output_width']}x{r['output_height']} "
                     f"{'mosaic' if r['mosaic'] else 'per camera'}{', cropped' if r['crop'] else ''}, {r['codec']}")
        target = f" (target {r['target_s']:g} s)" if r["target_s"] else ""
        lines.append(f"  median {r['median_s']:.2f} s{target}, p25-p75 {r['p25_s']:.2f}-{r['p75_s']:.2f} s, "
                     f"{r['frames_per_s']:.1f} frames/s, {r['repeats']} runs")
        lines.append("  stages of the median run (s): " + ", ".join(f"{k} {v:.2f}" for k, v in r["stages_s"].items())
                     + "  (decode: waiting for frames read in a background thread)")
    return "\n".join(lines)
