"""`stratapose validate SCENE`: print every problem of a scene folder (exit 2), or a summary (exit 0)."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "validate",
        help="check a scene folder and print every problem found",
        description="Read and validate a scene folder (scene.toml, calibration, people, frames, "
                    "init.json, groundtruth.jsonl). Prints every problem, one per line, and exits 2 "
                    "when there is any; otherwise prints a short summary and exits 0.",
    )
    p.add_argument("scene", metavar="SCENE", help="the scene folder")
    p.add_argument("--all-frames", action="store_true",
                   help="decode every frame (and mask) of every camera, not only the headers and first frames")
    return p


def decode_all(scene) -> list[str]:
    """Decode every frame of every camera (and every mask with segmentation ``masks``);
    one problem per file that fails, in camera and frame order."""
    from stratapose.errors import InputError
    from stratapose.scene.reader import FrameReader

    problems: list[str] = []
    masks = scene.segmentation.method == "masks"
    with FrameReader(scene) as reader:
        for name in scene.rig.names:
            for f in scene.frames:
                try:
                    reader.read_camera(name, f)
                except InputError as exc:
                    problems.append(str(exc))
                    if scene.sources[name].kind != "images":
                        break  # a video that fails once fails on every later frame
        if masks:
            for f in scene.frames:
                try:
                    reader.read_masks(f)
                except InputError as exc:
                    problems.append(str(exc))
    return problems


def run(args: argparse.Namespace) -> int:
    from stratapose.errors import SceneError
    from stratapose.scene.load import load_scene
    from stratapose.scene.sources import frame_ranges

    try:
        scene = load_scene(args.scene)
        if args.all_frames:
            found = decode_all(scene)
            if found:
                raise SceneError(found)
    except SceneError as exc:
        for problem in exc.problems:
            print(problem)
        n = len(exc.problems)
        print(f"stratapose validate: {n} problem{'s' if n != 1 else ''} in {args.scene}", file=sys.stderr)
        return 2
    print(f"scene {scene.name!r}: OK" + (f" (every frame of every camera decoded)" if args.all_frames else ""))
    print(f"  cameras      {len(scene.rig)}: {', '.join(scene.rig.names)}")
    init = f"init frame {scene.init_frame}" if scene.init is not None else "no init.json yet"
    gaps = "" if scene.contiguous else ", not contiguous: track needs contiguous frames"
    print(f"  frames       {frame_ranges(scene.frames)} ({len(scene.frames)} frames, {scene.fps:g} fps{gaps}), "
          f"{init}")
    for name, src in scene.sources.items():
        shift = f", sync offset {src.offset}" if src.offset else ""
        print(f"    {name}: {src.path} ({len(src.frames)} frames found: {frame_ranges(src.frames)}{shift})")
    print(f"  people       {len(scene.people)}: {', '.join(scene.person_ids)}")
    masks = "" if scene.segmentation.method != "masks" else (" ([masks])" if scene.mask_sources else " (masks/)")
    print(f"  segmentation {scene.segmentation.method}{masks}")
    if scene.padded_cameras:
        print(f"  padded       {', '.join(scene.padded_cameras)} (size_policy = \"pad\")")
    if scene.groundtruth_path is not None:
        print(f"  groundtruth  {scene.groundtruth_path.name}")
    return 0
