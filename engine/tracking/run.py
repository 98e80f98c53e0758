"""Tracking into an output folder: ``poses.jsonl``, ``run.json``, checkpoints and resume.

:func:`track_to_folder` is what ``stratapose track`` runs (the command only parses its
arguments). Resume (conventions, Tracker output): a line is written and flushed, then the
particle and random-generator state of that frame is saved atomically to
``checkpoint.npz``; a resumed run drops a trailing incomplete line and any line newer than
the checkpoint, loads it and tracks only the later frames, so that the file ends up
byte-identical to an uninterrupted run. It refuses when the config, seed, scene, version,
backend, frames or plugins differ from ``run.json``.
"""

from __future__ import annotations

import json
import logging
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stratapose import __version__
from stratapose.errors import InputError, NoDeviceError, OutputError
from stratapose.versions import package_versions

log = logging.getLogger("stratapose.track")

__all__ = ["track_to_folder", "RunSummary", "parse_frames", "check_trackable", "RESUME_KEYS", "RUN_FORMAT"]

#: run.json keys that must match for --resume.
RESUME_KEYS = ("scene", "config", "seed", "version", "backend", "frames")
#: run.json's format: 2 adds "plugins" (distribution and version of every plugin in use),
#: "bodies" (per person: body model, parameter names, parts, joints, dimensions tracked) and
#: "cue_timings_s"; readers accept 1 and 2. "scene_fps" and "scene_up" (the scene's frame rate
#: and up axis, for exports) are optional keys of format 2: older files lack them.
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


def check_trackable(scene: Any, frames: range | None = None) -> None:
    """Tracking needs a start pose (``init.json``) and contiguous frames (all of ``frames``,
    default the scene's whole span); raises :class:`InputError` otherwise."""
    folder = getattr(scene, "folder", None)
    if getattr(scene, "init", None) is None:
        where = folder / "init.json" if folder is not None else "init"
        raise InputError(f"{where}: missing: tracking starts from init.json (all 15 joints of every person at "
                         f"the first tracked frame); make one with `stratapose init {folder}` or write it by "
                         f"hand (a frame object, see the README's Scene folder)")
    have = scene.frames
    if isinstance(have, range):
        return
    wanted = frames if frames is not None else range(have[0], have[-1] + 1)
    present = set(have)
    for f in wanted:
        if f not in present:
            lacking = [name for name, src in getattr(scene, "sources", {}).items()
                       if src.native(f) not in (src.files if src.kind == "images" else src.frames)]
            by = f" (absent from camera{'s' if len(lacking) > 1 else ''} {', '.join(lacking)})" if lacking else ""
            raise InputError(f"{folder}: frame {f} is missing{by}: tracking needs contiguous frames; set "
                             f"frames = [first, last] in {folder / 'scene.toml'} to a stretch present in every "
                             f"camera, or add the frame")


def parse_frames(text: str | None, scene) -> range:
    """``A:B`` (inclusive scene frame numbers, A the init frame) as a range; None: every frame
    from the init frame on. Checks :func:`check_trackable`."""
    check_trackable(scene)
    frames = scene.frames
    frames = frames if isinstance(frames, range) else range(frames[0], frames[-1] + 1)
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


@dataclass(frozen=True)
class RunSummary:
    """What :func:`track_to_folder` did: frames tracked this run, seconds, the poses file."""

    frames_tracked: int
    seconds: float
    poses: Path
    complete: bool


def track_to_folder(scene: Any, out: str | Path, config: dict[str, Any], *, seed: int = 0,
                    frames: range | None = None, backend: str = "auto", device: str | None = None,
                    threads: int | None = None, resume: bool = False, force: bool = False,
                    save_colour: bool = False, progress: bool = False, registry: Any = None,
                    verify: bool = False) -> RunSummary:
    """Track a loaded scene into the folder ``out``.

    Parameters
    ----------
    scene : Scene
        A loaded scene folder (:func:`stratapose.load_scene`).
    out : the output folder (made when the tracker could be built).
    config : the effective config (:func:`stratapose.load_config`).
    frames : inclusive range from the init frame; default every frame.
    resume, force : continue an interrupted run / overwrite an existing one.
    save_colour : write the colour models built at the init frame into the scene folder.
    progress : a progress bar on a terminal.
    verify : fingerprint frames and masks by content hashes instead of size and mtime.

    Raises
    ------
    InputError
        Bad input (exit 2), naming the file, key or flag.
    OutputError
        The output cannot be written (exit 1); what was written stays resumable.
    """
    from stratapose.tracking import output
    from stratapose.tracking.fingerprint import fingerprint
    from stratapose.tracking.tracker import Tracker

    from stratapose.tracking.preflight import preflight

    cfg = config
    frames = parse_frames(None, scene) if frames is None else frames
    check_trackable(scene, frames)
    preflight(scene, cfg, seed, backend)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    poses = out / output.POSES
    run_path = out / output.RUN
    ident = {"scene": str(scene.folder.resolve()), "config": cfg, "seed": seed, "version": __version__,
             "backend": backend, "frames": [frames.start, frames.stop - 1]}
    previous_runs: list = []
    resume_from = None
    fresh = _never_checkpointed(out)
    if poses.exists() and not (resume or force) and not fresh:
        raise InputError(f"{poses} exists: use --resume to continue it or --force to overwrite it")
    if poses.exists() and fresh and not resume:
        log.info("%s: the run there was stopped before its first checkpoint: starting over", out)
    old: dict = {}
    inputs = fingerprint(scene, cfg, frames, verify=verify)
    if resume and fresh:
        log.info("%s: no checkpoint yet (stopped before the first frame was saved): starting over", out)
    elif resume:
        try:
            old = json.loads(run_path.read_text())
        except (FileNotFoundError, ValueError) as exc:
            raise InputError(f"{run_path}: cannot resume without a readable run.json ({exc})") from None
        differ = [k for k in RESUME_KEYS if old.get(k) != ident[k]]
        if differ:
            raise InputError(f"--resume: {', '.join(differ)} differ from {run_path}; use --force to start again")
        previous_runs = old.get("runs", [])
        resume_from = output.load_checkpoint(out)
        output.check_prefix(poses, frames.start, resume_from[0])
        _check_inputs(old, inputs, out, run_path, resume_from[0] - frames.start + 1)

    try:
        tracker = Tracker(scene, cfg, backend=backend, device=device, threads=threads, seed=seed, registry=registry)
    except NoDeviceError as exc:
        if device is not None:  # a named device that is not there is bad input
            raise InputError(f"--device {device}: {exc}") from None
        raise
    with tracker:
        try:
            return _track(tracker, out, frames, ident, old, previous_runs, resume_from,
                          resume and resume_from is not None, save_colour, progress, (inputs, verify))
        except OSError as exc:  # full disk, unwritable folder: exit 1, the output stays resumable
            where = exc.filename or out
            raise OutputError(f"{where}: cannot write the output ({exc.strerror or exc}); what was written is "
                              f"kept: free space or fix the permissions, then run again with --resume") from None


def _never_checkpointed(out: Path) -> bool:
    """True when ``out`` holds a run stopped before its first checkpoint: poses.jsonl with at
    most one complete line (a kill between the first line and its checkpoint), no checkpoint,
    and a run.json that says it is not complete; or nothing written yet."""
    from stratapose.tracking import output

    if (out / output.CHECKPOINT).exists():
        return False
    if not (out / output.POSES).exists():
        return True  # killed before run.json was complete, or nothing there yet
    if len(output.complete_lines(out / output.POSES)) > 1:
        return False
    try:  # only a folder our run wrote: run.json comes before poses.jsonl
        return json.loads((out / output.RUN).read_text()).get("complete") is False
    except (OSError, ValueError, AttributeError):
        return False


def _check_inputs(old: dict, inputs, out: Path, run_path: Path, kept: int) -> None:
    """--resume refuses when an input's fingerprint differs from run.json's, naming it."""
    from stratapose.tracking.fingerprint import INPUTS_FILE, compare

    before = old.get("inputs")
    if inputs is None or before is None:
        if inputs is not None:
            log.warning("%s records no input fingerprints (an older stratapose): the scene's files are not "
                        "checked", run_path)
        return
    record, detail = inputs
    if before.get("frames_by") != record.get("frames_by"):
        log.warning("%s fingerprinted frames by %s, this run by %s: only the scene's small files are compared "
                    "(resume with%s --verify to compare the frames)", run_path, before.get("frames_by"),
                    record.get("frames_by"), "" if before.get("frames_by") == "content" else "out")
    try:
        old_detail = json.loads((out / INPUTS_FILE).read_text())
    except (OSError, ValueError):
        old_detail = None
    changed = compare(before, {**record, "_detail": detail}, old_detail, kept)
    if changed:
        more = f" and {len(changed) - 5} more" if len(changed) > 5 else ""
        raise InputError(f"--resume: inputs changed since {run_path} was written: {'; '.join(changed[:5])}{more}; "
                         f"use --force to start again")


def _track(tracker, out: Path, frames: range, ident: dict, old: dict, previous_runs: list, resume_from, resume: bool,
           save_colour: bool, progress_bar: bool, inputs: tuple) -> RunSummary:
    from stratapose.tracking import output
    from stratapose.tracking.fingerprint import INPUTS_FILE, fingerprint

    poses = out / output.POSES
    run_path = out / output.RUN
    plugins = tracker.plugins_in_use()
    if resume:
        _check_plugins(old, plugins, run_path)
    tracker.setup()
    out.mkdir(parents=True, exist_ok=True)  # only once the tracker could be built
    fp, verify = inputs
    if save_colour:
        written = tracker.save_colour_models()
        for path in written:
            log.info("wrote colour model %s", path)
        if written:  # the colour models are inputs of a resumed run
            fp = fingerprint(tracker.scene, ident["config"], frames, verify=verify)
    if fp is not None:
        output.write_json_atomic(out / INPUTS_FILE, fp[1])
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
        "format_version": RUN_FORMAT, **ident, "device": tracker.compute.device,
        "backend_used": tracker.compute.backend, "versions": package_versions(), "plugins": plugins,
        "people": tracker.ids, "bodies": tracker.people_record(),
        "scene_fps": float(tracker.scene.fps), "scene_up": getattr(tracker.scene, "up", None),
        "host": socket.gethostname(), "inputs": fp[0] if fp is not None else None,
        "runs": previous_runs + [{"started": time.time(), "frames_tracked": 0}],
        "timings_s": {}, "complete": False,
    }
    output.write_json_atomic(run_path, record)
    writer = output.PosesWriter(poses, append=resume_from is not None)
    progress = None
    if progress_bar and sys.stdout.isatty():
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
        if tracker.reacquire is not None:  # this run's searches (a resumed run counts its own)
            record["reacquire"] = {k: round(v, 4) if isinstance(v, float) else v
                                   for k, v in tracker.reacquire.stats.items()}
        if tracker.limb_search is not None:
            record["limb_search"] = {k: round(v, 4) if isinstance(v, float) else v
                                     for k, v in tracker.limb_search.stats.items()}
        if tracker.budget is not None:  # passes spent, part-passes, frames that spent any
            record["budget"] = dict(tracker.budget.stats)
        record["runs"][-1]["seconds"] = round(elapsed, 3)
        record["runs"][-1]["fps"] = round(n / elapsed, 3) if elapsed > 0 else None
        record["complete"] = n == len(todo)
        try:
            output.write_json_atomic(run_path, record)
        except OSError:  # the disk filled up: the per-frame run.json and checkpoint stay resumable
            log.warning("%s: could not write the final run.json", run_path)
    log.info("tracked %d frames in %.1f s (%.2f fps); wrote %s", n, elapsed, n / max(elapsed, 1e-9), poses)
    return RunSummary(n, elapsed, poses, n == len(todo))
