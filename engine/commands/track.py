"""`stratapose track SCENE -o OUT`: track every person of a scene."""

from __future__ import annotations

import argparse
import logging

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("track", help="track every person of a scene; writes OUT/poses.jsonl and OUT/run.json")
    p.add_argument("scene", metavar="SCENE", help="scene folder")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--particles", type=int, default=None, metavar="N", help="particles per person (config: 500)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--config", default=None, metavar="FILE", help="tracker.toml")
    p.add_argument("--preset", default="default", choices=("default", "paper"),
                   help="paper: the paper's cues (overlap, edge, colour) with occlusion off")
    p.add_argument("--frames", default=None, metavar="A:B", help="inclusive frame range; A must be init.json's frame")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    p.add_argument("--device", default=None, metavar="NAME", help="OpenCL device (substring of its name)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="PoCL worker threads")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue an interrupted run in OUT")
    g.add_argument("--force", action="store_true", help="overwrite an existing OUT/poses.jsonl")
    p.add_argument("--verify", action="store_true",
                   help="fingerprint frames and masks by content hashes (default: size and modification "
                        "time); --resume then compares contents")
    p.add_argument("--save-colour", action="store_true",
                   help="save the colour models built at the init frame as SCENE/people/<id>.colour.npz")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (also when stdout is not a terminal)")
    p.add_argument("--log", default=None, metavar="FILE", help="also write the log to FILE")
    return p


def run(args: argparse.Namespace) -> int:
    if args.log:
        try:
            fh = logging.FileHandler(args.log)
        except OSError as exc:
            raise InputError(f"--log {args.log}: cannot write the log file ({exc})") from None
        fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        fh.setLevel(logging.INFO)
        logger = logging.getLogger("stratapose")
        logger.setLevel(logging.INFO)
        logger.addHandler(fh)
        try:
            return _run(args)
        finally:
            logger.removeHandler(fh)
            fh.close()
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    from stratapose.scene.load import load_scene
    from stratapose.tracking.config import load_config
    from stratapose.tracking.preflight import check_config, check_seed
    from stratapose.tracking.run import parse_frames, track_to_folder

    scene = load_scene(args.scene, truth=False)  # the tracker never opens groundtruth.jsonl
    cfg = load_config(args.config, preset=args.preset)
    if args.particles is not None:
        if args.particles < 2:
            raise InputError(f"--particles must be at least 2, got {args.particles}")
        cfg["tracker"]["particles"] = args.particles
    check_seed(args.seed)
    check_config(cfg, args.config or f"preset {args.preset}")
    track_to_folder(scene, args.out, cfg, seed=args.seed, frames=parse_frames(args.frames, scene),
                    backend=args.backend, device=args.device, threads=args.threads, resume=args.resume,
                    force=args.force, save_colour=args.save_colour, progress=not args.no_progress,
                    verify=args.verify)
    return 0
