"""`stratapose plot OUT [SCENE] -o FILE.png [--truth FILE] [--width PX]`: the figure of a tracker
run (:mod:`stratapose.evaluation.figure`)."""

from __future__ import annotations

import argparse


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "plot",
        help="plot a tracker run: trajectories, confidence per part, error against the truth",
        description=(
            "Write a PNG with one block per person: the pelvis position and the heights of the head, hands "
            "and feet over time, the confidence of every part with the frames where the tracker flagged a "
            "part shaded, and, with a truth (SCENE's groundtruth.jsonl or --truth), the mean joint error per "
            "frame (as 'stratapose evaluate' computes it)."
        ),
    )
    p.add_argument("out", metavar="OUT", help="tracker output folder holding poses.jsonl")
    p.add_argument("scene", metavar="SCENE", nargs="?", default=None,
                   help="the scene folder that was tracked (its people, up axis and groundtruth.jsonl)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.png", help="PNG file to write")
    p.add_argument("--truth", metavar="FILE", help="ground truth jsonl (default SCENE/groundtruth.jsonl)")
    p.add_argument("--width", type=int, default=1600, metavar="PX", help="figure width (default 1600)")
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.evaluation.figure import write_take_plot

    fig = write_take_plot(args.out, args.output, scene=args.scene, truth=args.truth, width=args.width)
    h, w = fig.image.shape[:2]
    print(f"wrote {args.output} ({w}x{h}, {len(fig.blocks)} people: {', '.join(fig.blocks)})")
    return 0
