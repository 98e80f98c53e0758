"""`stratapose track SCENE -o OUT`: track every person of a scene."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from stratapose import __version__
from stratapose.errors import InputError, NoDeviceError
from stratapose.versions import package_versions

log = logging.getLogger("stratapose.track")

#: run.json keys that must match for --resume.
RESUME_KEYS = ("scene", "config", "seed", "version", "backend", "frames")
#: run.json's format: 2 adds "plugins" (distribution and version of every plugin in use),
#: "bodies" (per person: body model, parameter names, parts, joints, dimensions tracked) and
#: "cue_timings_s"; readers accept 1 and 2.
RUN_FORMAT = 2


def _check_plugins(old: dict, plugins: dict, run_path: Path) -> None:
    """--resume refuses when a plugin's distribution or version differs from run.json's."""
    before = old.get("plugins")
    if before is None:  # format 1 kept no plugin versions: only built-ins can be trusted
        third = sorted(f"{k}:{n}" for k, t in plugins.items() for n, e in t.items() if e["distribution"] != "stratapose")
        if third:
            raise InputError(f"--resume: {run_path} (format 1) does not record plugin versions and this run uses "
                             f"third-party plugins {third}; use --force to start again")
        return
    differ = []
    for kind in sorted(set(before) | set(plugins)):
        a, b = before.get(kind, {}), plugins.get(kind, {})
        for name in sorted(set(a) | set(b)):
            if a.get(name) != b.get(name):
                differ.append(f"{kind[:-1] if kind.endswith('s') else kind} {name!r}: {a.get(name)} then, "
                              f"{b.get(name)} now")
    if differ:
        raise InputError(f"--resume: plugins differ from {run_path}: " + "; ".join(differ) + "; use --force to start "
                         "again")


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
    p.add_argument("--save-colour", action="store_true",
                   help="save the colour models built at the init frame as SCENE/people/<id>.colour.npz")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (also when stdout is not a terminal)")
    p.add_argument("--log", default=None, metavar="FILE", help="also write the log to FILE")
    return p


def parse_frames(text: str | None, scene) -> range:
    frames = scene.frames
    first = scene.init_frame
    if text is None:
        return range(first, frames.stop)
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--frames must be A:B (inclusive frame numbers), got {text!r}") from None
    if a != first:
        raise InputError(f"--frames {text}: A must be init.json's frame {first}")
    if b < a or b >= frames.stop:
        raise InputError(f"--frames {text}: B must be in {a}..{frames.stop - 1}")
    return range(a, b + 1)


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
    from stratapose.tracking import output
    from stratapose.tracking.config import load_config
    from stratapose.scene.load import load_scene
    from stratapose.tracking.tracker import Tracker

    scene = load_scene(args.scene, truth=False)  # the tracker never opens groundtruth.jsonl
    cfg = load_config(args.config, preset=args.preset)
    if args.particles is not None:
        if args.particles < 2:
            raise InputError(f"--particles must be at least 2, got {args.particles}")
        cfg["tracker"]["particles"] = args.particles
    frames = parse_frames(args.frames, scene)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    poses = out / output.POSES
    run_path = out / output.RUN
    ident = {"scene": str(scene.folder.resolve()), "config": cfg, "seed": args.seed, "version": __version__,
             "backend": args.backend, "frames": [frames.start, frames.stop - 1]}
    previous_runs: list = []
    resume_from = None
    if poses.exists() and not (args.resume or args.force):
        raise InputError(f"{poses} exists: use --resume to continue it or --force to overwrite it")
    if args.resume:
        import json

        try:
            old = json.loads(run_path.read_text())
        except (FileNotFoundError, ValueError) as exc:
            raise InputError(f"{run_path}: cannot resume without a readable run.json ({exc})") from None
        differ = [k for k in RESUME_KEYS if old.get(k) != ident[k]]
        if differ:
            raise InputError(f"--resume: {', '.join(differ)} differ from {run_path}; use --force to start again")
        previous_runs = old.get("runs", [])
        resume_from = output.load_checkpoint(out)

    try:
        tracker = Tracker(scene, cfg, backend=args.backend, device=args.device, threads=args.threads, seed=args.seed)
    except NoDeviceError as exc:
        if args.device is not None:  # a named device that is not there is bad input
            raise InputError(f"--device {args.device}: {exc}") from None
        raise
    plugins = tracker.plugins_in_use()
    if args.resume:
        _check_plugins(old, plugins, run_path)
    tracker.setup()
    out.mkdir(parents=True, exist_ok=True)  # only once the tracker could be built
    if args.save_colour:
        for path in tracker.save_colour_models():
            log.info("wrote colour model %s", path)
    todo = list(frames)
    if resume_from is not None:
        last, state, rng_state = resume_from
        tracker.restore(state, rng_state)
        if previous_runs:  # the killed run tracked up to the checkpoint, whatever run.json last said
            done_before = sum(int(r.get("frames_tracked", 0)) for r in previous_runs[:-1])
            previous_runs[-1]["frames_tracked"] = (last - frames.start + 1) - done_before
            previous_runs[-1]["last_frame"] = last
        output.truncate_to_frame(poses, last)
        todo = [f for f in frames if f > last]
    elif (out / output.CHECKPOINT).exists():
        (out / output.CHECKPOINT).unlink()
    record = {
        "format_version": RUN_FORMAT, **ident, "device": getattr(tracker.backend, "device", "cpu (numpy)"),
        "backend_used": tracker.backend.name, "versions": package_versions(), "plugins": plugins,
        "people": tracker.ids, "bodies": tracker.people_record(),
        "runs": previous_runs + [{"started": time.time(), "frames_tracked": 0}],
        "timings_s": {}, "complete": False,
    }
    output.write_json_atomic(run_path, record)
    writer = output.PosesWriter(poses, append=resume_from is not None)
    progress = None
    if not args.no_progress and sys.stdout.isatty():
        from tqdm import tqdm

        progress = tqdm(total=len(frames), initial=len(frames) - len(todo), unit="frame", desc="tracking")
    t_start = time.perf_counter()

    def emit(frame: int, estimates: dict) -> None:
        writer.write(output.frame_line(frame, estimates, tracker.layout))
        output.save_checkpoint(out, frame, tracker.state(), tracker.rng.bit_generator.state)
        record["runs"][-1]["frames_tracked"] += 1
        record["runs"][-1]["last_frame"] = frame
        output.write_json_atomic(run_path, record)  # a killed run still says how far it got
        if progress is not None:
            progress.update(1)

    try:
        tracker.run(todo, emit)
    finally:
        writer.close()
        if progress is not None:
            progress.close()
        elapsed = time.perf_counter() - t_start
        n = record["runs"][-1]["frames_tracked"]
        record["timings_s"] = {k: round(v, 4) for k, v in tracker.timings.items()}
        record["cue_timings_s"] = {k: round(v, 4) for k, v in tracker.cue_timings.items()}
        record["runs"][-1]["seconds"] = round(elapsed, 3)
        record["runs"][-1]["fps"] = round(n / elapsed, 3) if elapsed > 0 else None
        record["complete"] = n == len(todo)
        output.write_json_atomic(run_path, record)
    log.info("tracked %d frames in %.1f s (%.2f fps); wrote %s", n, elapsed, n / max(elapsed, 1e-9), poses)
    return 0
