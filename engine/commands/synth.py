"""`stratapose synth OUT`: render a synthetic studio take and write it as a scene folder."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stratapose.errors import InputError
from stratapose.synth.names import MAX_PEOPLE, MOTIONS


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "synth",
        help="render a synthetic multi-camera studio take with exact ground truth",
        description=(
            "Render one to four moving people (alice, bob, carol, dave) seen by a ring of calibrated "
            "cameras in front of a blue screen, and write a scene folder (JPEG frames, PNG masks, "
            "calibration, person files, init.json, groundtruth.jsonl)."
        ),
    )
    p.add_argument("out", metavar="OUT", help="scene folder to write (new or empty, unless --force)")
    p.add_argument("--people", type=int, default=1, metavar="P",
                   help=f"number of people, 1 to {MAX_PEOPLE}: alice, bob, carol, dave (default 1)")
    p.add_argument("--cameras", type=int, default=5, metavar="N", help="number of cameras on the ring (default 5)")
    p.add_argument("--num-frames", type=int, default=50, metavar="F", help="number of frames (default 50)")
    p.add_argument("--fps", type=float, default=25.0, metavar="R", help="frame rate (default 25)")
    p.add_argument(
        "--motion", default="walk", metavar="|".join(MOTIONS) + "|FILE.bvh[,FILE.bvh...]",
        help="walk (a circle; several people spread round it), wave (arms; several people on a circle "
             "facing its centre), bump (two people pass close; needs --people 2), exit (walk straight "
             "out through the studio's backdrop, 5 m from the centre, stand there seen by no camera, turn and walk "
             "back; 226 to 376 frames at 25 fps; the truth marks a person absent in frames no camera sees), a BVH "
             "file (for everybody), "
             "or one BVH file per person separated by commas (A.bvh,B.bvh,...; as many as --people)",
    )
    p.add_argument(
        "--placement", default=None, metavar="ring[:R]|X:Y[:DEG],...",
        help="where a BVH take's people stand (each take's pelvis path centred on its slot): ring:R puts "
             "person p of P at angle 360 p / P degrees on a circle of R metres (default 1) about the "
             "studio centre, a walking take heading counter-clockwise along it, a take in place facing "
             "the centre; X:Y:DEG,... gives each person's centre (m) and the heading (degrees from +x) "
             "of its travel, or its facing if it stays in place. Default: one person centred, one file "
             "for two people side by side 1.5 m apart, otherwise ring:1",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, metavar="F",
        help="BVH takes: play the motion F times faster (F > 0; 1.5 is 1.5x faster, 0.5 half speed): the "
             "retargeted joint positions are resampled in time by linear interpolation between the two "
             "nearest source frames, as for a change of --fps (default 1)",
    )
    p.add_argument(
        "--start-frame", type=int, default=0, metavar="S",
        help="BVH takes: skip the first S frames (at --fps, after --speed) and place the take as if it "
             "began there, e.g. to keep a long walk inside the cameras' views (default 0)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument(
        "--model-error", default=None, metavar="L,R,J",
        help="write a mismatched tracking model: people/*.toml with every length times 1+L and every "
             "radius times 1+R, init.json joints with Gaussian noise of J metres per coordinate (the "
             "images and groundtruth.jsonl stay true), e.g. 0.03,0.10,0.02",
    )
    p.add_argument("--no-init", action="store_true",
                   help="do not write init.json (as a user starts a scene; the scene then does not validate "
                        "until one is made); with --model-error give J = 0")
    p.add_argument("--height-only", action="store_true",
                   help="person files hold only the height (every length and radius then comes from it by "
                        "the person file's defaults, as a user starts); the images stay true. Not with "
                        "--model-error")
    p.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    p.add_argument("--force", action="store_true", help="overwrite a scene already in OUT")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``; anything else is an InputError."""
    parts = text.lower().split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = int(parts[0]), int(parts[1])
    except ValueError:
        raise InputError(f"--size must be WxH in pixels, e.g. 640x480, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise InputError(f"--size must be between 16x16 and 8192x8192 pixels, got {text!r}")
    return w, h


def check_args(args: argparse.Namespace) -> tuple[int, int]:
    """Validate the flags; returns the image size. Bad values raise InputError."""
    if args.cameras < 1:
        raise InputError(f"--cameras must be at least 1, got {args.cameras}")
    if args.num_frames < 1:
        raise InputError(f"--num-frames must be at least 1, got {args.num_frames}")
    if not (np.isfinite(args.fps) and 0 < args.fps <= 1000):
        raise InputError(f"--fps must be a positive number of frames per second (at most 1000), got {args.fps}")
    if args.seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {args.seed}")
    from stratapose.synth.take import check_take

    error = parse_model_error(args.model_error) if args.model_error is not None else None
    check_take(args.people, args.motion, error, args.placement, not args.no_init, args.height_only, args.speed,
               args.start_frame)
    return parse_size(args.size)


def parse_model_error(text: str) -> tuple[float, float, float]:
    """``"0.03,0.10,0.02"`` -> (length error, radius error, joint noise in metres)."""
    try:
        vals = tuple(float(x) for x in text.split(","))
        if len(vals) != 3:
            raise ValueError
    except ValueError:
        raise InputError(f"--model-error must be L,R,J (three numbers), got {text!r}") from None
    L, R, J = vals
    if not all(np.isfinite(vals)) or L <= -1 or R <= -1 or J < 0:
        raise InputError(f"--model-error: expected L > -1, R > -1 and J >= 0, got {text!r}")
    return L, R, J


def run(args: argparse.Namespace) -> int:
    from stratapose.synth.take import synthesise


    size = check_args(args)
    error = parse_model_error(args.model_error) if args.model_error is not None else None
    take = synthesise(args.out, people=args.people, cameras=args.cameras, num_frames=args.num_frames, fps=args.fps,
                      motion=args.motion, seed=args.seed, size=size, model_error=error, force=args.force,
                      progress=not args.no_progress, placement=args.placement, write_init=not args.no_init,
                      height_only=args.height_only, speed=args.speed, start_frame=args.start_frame)
    summary = take.summary
    print(
        f"wrote scene {summary.folder} ({summary.num_frames} frames, {len(summary.cameras)} cameras "
        f"{size[0]}x{size[1]}, people {', '.join(summary.people)}, motion {take.name}) in {take.seconds:.1f} s"
    )
    return 0
