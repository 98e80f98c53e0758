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
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.errors import SceneError
    from stratapose.scene.load import load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        for problem in exc.problems:
            print(problem)
        n = len(exc.problems)
        print(f"stratapose validate: {n} problem{'s' if n != 1 else ''} in {args.scene}", file=sys.stderr)
        return 2
    print(f"scene {scene.name!r}: OK")
    print(f"  cameras      {len(scene.rig)}: {', '.join(scene.rig.names)}")
    print(f"  frames       {scene.frames.start}-{scene.frames.stop - 1} ({len(scene.frames)} frames, "
          f"{scene.fps:g} fps), init frame {scene.init_frame}")
    print(f"  people       {len(scene.people)}: {', '.join(scene.person_ids)}")
    print(f"  segmentation {scene.segmentation.method}")
    if scene.padded_cameras:
        print(f"  padded       {', '.join(scene.padded_cameras)} (size_policy = \"pad\")")
    if scene.groundtruth_path is not None:
        print(f"  groundtruth  {scene.groundtruth_path.name}")
    return 0
