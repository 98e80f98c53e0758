"""`stratapose bench track`: end-to-end tracking speed on synth scenes.

Cases (as ``bench kernels``): light = one person walking, 3 cameras, 500
particles; heavy = two people bumping, 5 cameras, 1000 particles per person;
640x480. ``recovery`` (not in ``all``) = one person walking out of the volume and
back (``synth --motion exit``), 5 cameras, 500 particles, 230 frames at 25 fps
tracked whole (``--frames`` does not apply): the person is lost, reported absent
for about 70 frames and re-acquired (the searches' count and seconds are in the
record's ``reacquire``; with ``[budget] passes`` on, the passes spent are in ``budget``). Each repeat builds a fresh tracker on the same scene, tracks the same
frames and times them (set-up — colour model, kernel build, first frame keying
— is reported separately); the record gives the median and spread of frames
per second and the per-stage seconds per frame of the median run (the stages
of ``run.json``). A NumPy-backend run of a few frames in the same process is the
baseline ratio (``--no-reference`` skips it).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from stratapose.synth.names import default_motion
from stratapose.tracking.tracker import STAGES


@dataclass(frozen=True)
class TrackCase:
    name: str
    people: int
    cameras: int
    particles: int
    size: tuple[int, int] = (640, 480)
    motion_name: str | None = None  # default: walk for one person, bump for two
    num_frames: int | None = None  # frames of the scene, all tracked (default: --frames)

    @property
    def motion(self) -> str:
        return self.motion_name or default_motion(self.people)


LIGHT = TrackCase("light", 1, 3, 500)
HEAVY = TrackCase("heavy", 2, 5, 1000)
RECOVERY = TrackCase("recovery", 1, 5, 500, motion_name="exit", num_frames=230)


def make_scene(case: TrackCase, folder: Path, frames: int, seed: int) -> Path:
    """Synthesise the case's scene into ``folder``."""
    from stratapose.synth.take import synthesise

    out = folder / f"{case.name}-{case.people}p-{case.cameras}c-{case.size[0]}x{case.size[1]}"
    synthesise(out, people=case.people, motion=case.motion, cameras=case.cameras, num_frames=frames,
               size=case.size, seed=seed, force=True)
    return out


def time_tracking(scene_path: Path, cfg: dict, frames: int, backend: str, device: str | None,
                  threads: int | None, seed: int) -> dict[str, Any]:
    """One timed run: returns fps, setup seconds and per-stage seconds per frame."""
    from stratapose.scene.load import load_scene
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(scene_path, truth=False)
    t0 = time.perf_counter()
    tracker = Tracker(scene, cfg, backend=backend, device=device, threads=threads, seed=seed)
    tracker.setup()
    t1 = time.perf_counter()
    todo = list(scene.frames)[scene.frames.index(scene.init_frame):][:frames]
    tracker.run(todo, lambda f, e: None)
    t2 = time.perf_counter()
    n = len(todo)
    reacquire = dict(tracker.reacquire.stats) if tracker.reacquire is not None else None
    budget = dict(tracker.budget.stats) if tracker.budget is not None else None
    return {"fps": n / (t2 - t1), "setup_s": t1 - t0, "frames": n, "backend": tracker.backend.name,
            "device": getattr(tracker.backend, "device", "cpu (numpy)"),
            "stages_ms_per_frame": {k: 1000.0 * tracker.timings[k] / n for k in STAGES}, "reacquire": reacquire,
            "budget": budget}


def run_track_bench(cases: list[TrackCase], frames: int = 30, repeats: int = 3, backend: str = "auto",
                    device: str | None = None, threads: int | None = None, seed: int = 0,
                    reference_frames: int = 3, preset: str = "default", config: str | None = None,
                    log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Run every case; returns one record per case (see the module docstring)."""
    from stratapose.tracking.config import load_config

    records = []
    with tempfile.TemporaryDirectory(prefix="stratapose-bench-") as tmp:
        for case in cases:
            n_frames = case.num_frames or frames
            log(f"{case.name}: synthesising {case.people} person(s), {case.cameras} cameras, {n_frames} frames"
                f"{f', motion {case.motion}' if case.motion_name else ''}")
            scene = make_scene(case, Path(tmp), n_frames, seed)
            cfg = load_config(config, preset=preset)
            cfg["tracker"]["particles"] = case.particles
            runs = []
            for r in range(repeats):
                runs.append(time_tracking(scene, cfg, n_frames, backend, device, threads, seed))
                log(f"{case.name}: run {r + 1}/{repeats}: {runs[-1]['fps']:.2f} frames/s")
            fps = sorted(x["fps"] for x in runs)
            median = statistics.median(fps)
            mid = min(runs, key=lambda x: abs(x["fps"] - median))
            ref = None
            if reference_frames > 0 and runs[0]["backend"] != "numpy":
                log(f"{case.name}: NumPy reference on {reference_frames} frames")
                ref = time_tracking(scene, cfg, reference_frames, "numpy", None, None, seed)["fps"]
            q = statistics.quantiles(fps, n=4) if len(fps) > 1 else [fps[0]] * 3
            records.append({
                "case": case.name, "people": case.people, "cameras": case.cameras, "particles": case.particles,
                "width": case.size[0], "height": case.size[1], "frames": n_frames, "repeats": repeats,
                "motion": case.motion,
                "cues": cfg["tracker"]["cues"], "occlusion": cfg["tracker"]["occlusion"],
                "backend": runs[0]["backend"], "device": runs[0]["device"],
                "median_fps": median, "p25_fps": q[0], "p75_fps": q[2],
                "median_ms_per_frame": 1000.0 / median, "setup_s": mid["setup_s"],
                "stages_ms_per_frame": mid["stages_ms_per_frame"],
                "numpy_fps": ref, "speedup_vs_numpy": (median / ref) if ref else None,
                "reacquire": mid["reacquire"], "budget": mid["budget"],
            })
    return records


def format_records(records: list[dict[str, Any]]) -> str:
    lines = []
    for r in records:
        lines.append(f"{r['case']}: {r['people']} person(s), {r['cameras']} cameras, {r['particles']} particles, "
                     f"{r['width']}x{r['height']}, cues {', '.join(r['cues'])}, occlusion {r['occlusion']}, "
                     f"{r['backend']} ({r['device']})")
        lines.append(f"  median {r['median_fps']:.2f} frames/s ({r['median_ms_per_frame']:.0f} ms/frame), "
                     f"p25-p75 {r['p25_fps']:.2f}-{r['p75_fps']:.2f}, {r['repeats']} runs of {r['frames']} frames; "
                     f"set-up {r['setup_s']:.1f} s")
        st = r["stages_ms_per_frame"]
        lines.append("  ms per frame: " + ", ".join(f"{k} {v:.1f}" for k, v in st.items())
                     + "  (decode, segmentation and per-frame packing run in a background thread)")
        rq = r.get("reacquire")
        if rq and (rq["carves"] or rq["searches"]):
            lines.append(f"  re-acquisition (median run): {rq['carves']} hulls carved in {rq['carve_s']:.1f} s, "
                         f"{rq['searches']} searches in {rq['search_s']:.1f} s, {rq['found']} kept, reported absent "
                         f"{rq['absent']} time(s)")
        bu = r.get("budget")
        if bu is not None:
            lines.append(f"  adaptive budget (median run): {bu['passes']} extra passes on {bu['frames']} of "
                         f"{r['frames']} frames")
        if r["numpy_fps"]:
            lines.append(f"  NumPy backend: {r['numpy_fps']:.3f} frames/s; speed-up {r['speedup_vs_numpy']:.1f}x")
    return "\n".join(lines)
