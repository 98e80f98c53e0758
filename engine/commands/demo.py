"""`stratapose demo`: the built-in demo on a synthetic two-person studio take.

Synthesises a short two-person bump scene (five cameras, 640x480), tracks both
people, evaluates the result against the ground truth, and writes a contact
sheet with the tracked model, the figure of the run, one BVH per person (``bvh/``) and,
with the video extra (``pip install "stratapose[video]"``), a short overlay video (a cropped
mosaic). With OpenCL it finishes in about a minute here; when only the NumPy backend is
available it shrinks the take and the particle count (and says so).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from stratapose.errors import InputError

MARKER = ".stratapose-demo"


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "demo",
        help="synthesise a two-person scene, track it, evaluate it, write a contact sheet",
        description="Synthesise a short two-person bump take (5 cameras, 640x480), track both people, "
        "evaluate against the ground truth and write a contact sheet with the tracked model.",
    )
    p.add_argument("-o", "--out", default="stratapose-demo", metavar="DIR",
                   help="output folder (default ./stratapose-demo; a previous demo there is replaced)")
    p.add_argument("--num-frames", type=int, default=50, metavar="F", help="frames to synthesise (default 50)")
    p.add_argument("--particles", type=int, default=500, metavar="N", help="particles per person (default 500)")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _prepare(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise InputError(f"{out}: exists and is not a folder")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise InputError(f"{out}: folder is not empty and was not written by 'stratapose demo'; "
                             "choose another with -o")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / MARKER).write_text("written by stratapose demo; replaced by the next demo run\n")


def _opencl_available() -> bool:
    """True when an OpenCL device is found (a platform query; no kernels are built)."""
    from stratapose.backends.opencl_env import prepare_pocl

    prepare_pocl()
    try:
        import pyopencl as cl

        return any(p.get_devices() for p in cl.get_platforms())
    except Exception:
        return False


#: The demo's overlay video: a mosaic of the five views, cropped to the people.
VIDEO_SIZE = (960, 484)


def _overlay_video(scene, track: Path, path: Path, progress: bool) -> str:
    """Render the demo's overlay video; without PyAV, say how to get it instead."""
    import importlib

    from stratapose.render.take import render_take

    try:
        importlib.import_module("av")
    except ImportError:
        return 'skipped: writing video needs the video extra (pip install "stratapose[video]")'
    result = render_take(track, scene, path, mosaic=True, crop=True, size=VIDEO_SIZE, progress=progress)
    return f"{path}  (all views cropped to the people, {result.size[0]}x{result.size[1]})"


def run(args: argparse.Namespace) -> int:
    import json

    from stratapose.api import load_config, load_scene
    from stratapose.evaluation.report import evaluate_run, write_error_plot
    from stratapose.evaluation.show import write_frame_sheet
    from stratapose.export.run import export_run
    from stratapose.synth.take import synthesise
    from stratapose.tracking.run import track_to_folder

    out = Path(args.out)
    _prepare(out)
    scene_dir = out / "scene"
    track = out / "track"
    sheet = out / "sheet.png"
    plot = out / "error.png"
    frames, particles, backend = args.num_frames, args.particles, args.backend
    if frames < 2:
        raise InputError(f"--num-frames must be at least 2, got {frames}")
    if particles < 2:
        raise InputError(f"--particles must be at least 2, got {particles}")
    note = ""
    if backend == "numpy" or (backend == "auto" and not _opencl_available()):
        why = "NumPy backend asked for" if backend == "numpy" else "no OpenCL device"
        frames, particles, backend = min(frames, 20), min(particles, 150), "numpy"
        note = (f"  ({why}: the NumPy backend is slow, so the demo is shrunk to {frames} frames "
                f"and {particles} particles per person)")
        print(note.strip())
    progress = not args.no_progress
    t0 = time.perf_counter()
    synthesise(scene_dir, people=2, motion="bump", num_frames=frames, seed=args.seed, force=True, progress=progress)
    t1 = time.perf_counter()
    scene = load_scene(scene_dir)  # validates the folder
    config = load_config(overrides={"tracker": {"particles": particles}})
    track_to_folder(scene, track, config, seed=args.seed, backend=backend, force=True, progress=progress)
    t2 = time.perf_counter()
    result = evaluate_run(track, scene_dir)
    (out / "evaluation.json").write_text(json.dumps(result.to_json(), indent=2) + "\n")
    write_error_plot(result, plot, scene=scene)
    mid = frames // 2
    write_frame_sheet(scene, sheet, mid, track / "poses.jsonl")
    bvh_files = [p for p in export_run(track, "bvh", out / "bvh") if p.suffix == ".bvh"]
    t3 = time.perf_counter()
    video_note = _overlay_video(scene, track, out / "overlay.mp4", progress)
    t4 = time.perf_counter()
    run_info = json.loads((track / "run.json").read_text())
    fps = run_info["runs"][-1].get("fps")
    ev = result.to_json()
    print()
    print("stratapose demo: two people bumping, 5 cameras, 640x480")
    print(f"  scene:        {scene_dir}  ({frames} frames, synthesised in {t1 - t0:.1f} s)")
    print(f"  tracking:     {track / 'poses.jsonl'}  ({particles} particles per person, backend "
          f"{run_info['backend_used']}, {t2 - t1:.1f} s, {fps} frames/s)")
    print(f"  mean joint error: {ev['overall_mm']:.1f} mm")
    for pid, per in ev["people"].items():
        print(f"    {pid}: {per['mean_mm']:.1f} mm, PCK@50 {per['pck_50']:.2f}, PCK@100 {per['pck_100']:.2f}, "
              f"longest lost run {per['longest_lost_run']} frames")
    print(f"  evaluation:   {out / 'evaluation.json'}, plot {plot} (trajectories, confidence, error)")
    print(f"  contact sheet: {sheet}  (frame {mid}: truth and tracked skeletons, tracked outlines; {t3 - t2:.1f} s)")
    print(f"  BVH:          {', '.join(str(p) for p in bvh_files)}  (Blender: File > Import > Motion Capture "
          f"(.bvh), scale 0.01; docs/export.md)")
    print(f"  overlay video: {video_note}" + (f"  ({t4 - t3:.1f} s)" if (out / "overlay.mp4").exists() else ""))
    if note:
        print(note)
    return 0
