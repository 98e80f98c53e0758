"""`stratapose render OUT SCENE -o FILE [--cameras ...] [--frames A:B] [--mosaic] [--crop] [--size WxH]`:
the footage with the tracked people drawn on it, as video (:mod:`stratapose.render.take`)."""

from __future__ import annotations

import argparse

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "render",
        help="write videos of the footage with the tracked skeletons and model outlines",
        description=(
            "Write the footage with each tracked person drawn in their colour: the model outline and "
            "skeleton of the tracked pose, the parts the tracker flagged in red, the frame number and each "
            "person's confidence (the mean over the parts). One video per camera ({camera} in the file name) "
            "or, with --mosaic, one video of all cameras. Needs the video extra: pip install \"stratapose[video]\"."
        ),
    )
    p.add_argument("out", metavar="OUT", help="tracker output folder holding poses.jsonl")
    p.add_argument("scene", metavar="SCENE", help="the scene folder that was tracked")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="video file (.mp4, .mkv or .mov); {camera} is replaced by each camera's name")
    p.add_argument("--cameras", nargs="+", metavar="NAME",
                   help="cameras to render (names, or comma-separated; default every camera)")
    p.add_argument("--frames", metavar="A:B", help="inclusive scene frames (default: the frames poses.jsonl has)")
    p.add_argument("--mosaic", action="store_true", help="one video with every chosen camera in a grid")
    p.add_argument("--crop", action="store_true",
                   help="follow the people: each view is a window around them, smoothed over time")
    p.add_argument("--size", metavar="WxH",
                   help="video size in pixels, even (a mosaic's whole size; default the camera's size; a mosaic "
                        "at most 2000 wide)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (also off when stdout is not a "
                                                              "terminal)")
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.commands.synth import parse_size
    from stratapose.render.take import render_take

    size = None
    if args.size is not None:
        size = parse_size(args.size)
    if args.frames is not None and ":" not in args.frames:
        raise InputError(f"--frames must be A:B (inclusive scene frame numbers), got {args.frames!r}")
    result = render_take(args.out, args.scene, args.output, cameras=args.cameras, frames=args.frames,
                         mosaic=args.mosaic, crop=args.crop, size=size, progress=not args.no_progress)
    codec = "H.264" if result.h264 else result.codec
    for path in result.paths.values():
        print(f"wrote {path} ({len(result.frames)} frames {result.frames[0]}-{result.frames[-1]}, "
              f"{result.size[0]}x{result.size[1]}, {codec})")
    return 0
