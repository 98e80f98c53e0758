"""`stratapose show SCENE --frame K -o sheet.png [--poses OUT/poses.jsonl]`: a contact sheet
(:mod:`stratapose.evaluation.show`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "show",
        help="write a contact sheet of all views at one frame",
        description=(
            "Write a contact sheet: every camera's view at one frame, cropped to the people, with the "
            "ground-truth skeleton (groundtruth.jsonl, or init.json at its frame; white) and, with --poses, "
            "each person's tracked skeleton and model outline in their colour (parts the tracker flagged in "
            "red), and a legend."
        ),
    )
    p.add_argument("scene", metavar="SCENE", help="scene folder")
    p.add_argument("--frame", type=int, default=None, metavar="K",
                   help="scene frame number (default: init.json's frame, else the first frame)")
    p.add_argument("-o", "--output", required=True, metavar="SHEET.png", help="image file to write")
    p.add_argument("--poses", default=None, metavar="POSES.jsonl", help="tracker output to overlay")
    p.add_argument("--max-width", type=int, default=2000, metavar="PX", help="sheet width limit (default 2000)")
    p.add_argument("--full", action="store_true", help="whole views instead of views cropped to the people")
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.evaluation.show import write_frame_sheet
    from stratapose.scene.load import load_scene

    scene = load_scene(args.scene)
    out = Path(args.output)
    if out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        hint = " (for a video of the take: stratapose render OUT SCENE -o FILE)" if out.suffix.lower() in (
            ".mp4", ".mkv", ".mov", ".avi") else ""
        raise InputError(f"-o {out}: the sheet is written as .png or .jpg, got {out.suffix or 'no suffix'!r}{hint}")
    sheet = write_frame_sheet(scene, out, args.frame, args.poses, args.max_width, crop=not args.full)
    if not sheet.truth:
        init = f"init.json at frame {scene.init_frame}" if scene.init is not None else "no init.json"
        print(f"stratapose show: no ground truth for frame {sheet.frame} (groundtruth.jsonl, or {init}): "
              f"no skeleton drawn", file=sys.stderr)
    print(f"wrote {out} ({sheet.image.shape[1]}x{sheet.image.shape[0]}, {sheet.views} views, frame {sheet.frame})")
    return 0
