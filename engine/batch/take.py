"""One take of a batch, run in a worker: validate, track (or resume, or skip), export, evaluate.

:func:`run_take` never raises: it returns (and writes to ``OUT/<take>/result.json``) a result
dict with the take's ``state`` (``done``, ``skipped``, ``failed``), ``exit_code`` (0, 1 or 2
as the commands would give), ``frames``, ``fps``, ``message``, ``mean_error_mm`` (None
without a ground truth), ``resumed`` and the worker's ``host``. The take's log goes to
``OUT/<take>/take.log``.
"""

from __future__ import annotations

import json
import logging
import socket
import threading
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["run_take", "RESULT", "LOG"]

RESULT = "result.json"
LOG = "take.log"


class _ThisThread(logging.Filter):
    """Only the records of the thread running the take (a Dask worker runs tasks in threads)."""

    def __init__(self) -> None:
        super().__init__()
        self.ident = threading.get_ident()

    def filter(self, record: logging.LogRecord) -> bool:
        return record.thread == self.ident


def _plan(out: Path, ident: dict, host: str) -> tuple[str, str]:
    """("skip" | "resume" | "start" | "restart", reason) for a take's output folder."""
    from stratapose.tracking.run import RESUME_KEYS

    try:
        old = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return ("start", "") if not (out / "poses.jsonl").exists() else ("restart", "no readable run.json")
    same = [k for k in RESUME_KEYS if old.get(k) != ident[k]]
    if same:
        return "restart", f"started over: {', '.join(same)} changed since the earlier run"
    if old.get("complete"):
        return "skip", "finished earlier"
    if not (out / "checkpoint.npz").exists():
        return "start", ""
    if old.get("host", host) != host:
        return "restart", (f"started over: interrupted on host {old.get('host')}, now on {host} (a resume is only "
                           f"byte-identical on the same machine and backend)")
    return "resume", ""


def _export(out: Path, formats: list[str]) -> list[str]:
    from stratapose.export.run import export_run

    done = []
    for fmt in formats:
        dest = out / fmt
        if (dest / "export.json").is_file():
            continue
        export_run(out, fmt, dest, force=True)
        done.append(fmt)
    return done


def _evaluate(out: Path, scene_folder: Path) -> float | None:
    if not (scene_folder / "groundtruth.jsonl").is_file():
        return None
    from stratapose.evaluation.report import evaluate_run

    value = evaluate_run(out, scene_folder).to_json().get("overall_mm")
    return None if value is None else float(value)


def _write(out: Path, result: dict) -> None:
    from stratapose.tracking.output import write_json_atomic

    try:
        write_json_atomic(out / RESULT, result)
    except OSError:
        pass


def run_take(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one take. ``spec``: ``name``, ``scene``, ``config`` (path or None), ``overrides``,
    ``seed``, ``out`` (the take's folder), ``formats`` (exports), ``backend``, ``threads``,
    ``particles`` (None: the config's)."""
    from stratapose.errors import StrataposeError

    out = Path(spec["out"])
    host = socket.gethostname()
    result: dict[str, Any] = {"take": spec["name"], "scene": str(spec["scene"]), "state": "failed", "exit_code": 1,
                              "frames": 0, "fps": None, "message": "", "mean_error_mm": None, "resumed": False,
                              "host": host, "attempt": spec.get("attempt", 1), "seconds": None}
    t0 = time.perf_counter()
    try:
        out.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(out / LOG)
    except OSError as exc:
        result["message"] = f"{out}: cannot write the take's folder ({exc.strerror or exc})"
        return result
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    handler.setLevel(logging.INFO)
    handler.addFilter(_ThisThread())
    logger = logging.getLogger("stratapose")
    old_level = logger.level
    logger.setLevel(logging.INFO)
    logger.addHandler(handler)
    try:
        result.update(_run(spec, out, host))
    except StrataposeError as exc:
        result.update(state="failed", exit_code=exc.exit_code, message=str(exc))
        logger.error("take %s failed: %s", spec["name"], exc)
    except Exception as exc:  # a bug, not bad input: exit 1, the traceback in the take's log
        result.update(state="failed", exit_code=1, message=f"{type(exc).__name__}: {exc}")
        logger.error("take %s failed:\n%s", spec["name"], traceback.format_exc())
    finally:
        result["seconds"] = round(time.perf_counter() - t0, 3)
        if result["state"] == "failed":  # what a failed take kept (resumable)
            try:
                result["frames"] = (out / "poses.jsonl").read_bytes().count(b"\n")
            except OSError:
                pass
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        handler.close()
    _write(out, result)
    return result


def _run(spec: dict, out: Path, host: str) -> dict:
    from stratapose import __version__
    from stratapose.api import load_config
    from stratapose.scene.load import load_scene
    from stratapose.tracking.preflight import check_config, check_seed
    from stratapose.tracking.run import parse_frames, track_to_folder

    log = logging.getLogger("stratapose.batch")
    scene = load_scene(spec["scene"], truth=True)  # validates groundtruth.jsonl too, for the evaluation
    overrides = dict(spec.get("overrides") or {})
    if spec.get("particles") is not None:
        overrides.setdefault("tracker", {})
        overrides["tracker"] = {**overrides["tracker"], "particles": int(spec["particles"])}
    source = str(spec["config"]) if spec.get("config") else "defaults"
    cfg = load_config(spec.get("config"), overrides=overrides or None)
    check_seed(spec["seed"], "seed")
    check_config(cfg, source)
    frames = parse_frames(None, scene)
    backend = spec.get("backend", "auto")
    ident = {"scene": str(scene.folder.resolve()), "config": cfg, "seed": spec["seed"], "version": __version__,
             "backend": backend, "frames": [frames.start, frames.stop - 1]}
    plan, reason = _plan(out, ident, host)
    if reason:
        log.info("take %s: %s", spec["name"], reason)
    res: dict[str, Any] = {"message": reason, "resumed": plan == "resume"}
    if plan != "skip":
        track_to_folder(scene, out, cfg, seed=spec["seed"], frames=frames, backend=backend,
                        threads=spec.get("threads"), resume=plan == "resume", force=plan == "restart")
    run = json.loads((out / "run.json").read_text())
    runs = run.get("runs", [])
    tracked = sum(int(r.get("frames_tracked", 0)) for r in runs)
    secs = sum(float(r.get("seconds") or 0) for r in runs)
    res.update(state="skipped" if plan == "skip" else "done", exit_code=0, frames=tracked,
               fps=round(tracked / secs, 3) if secs > 0 else None)
    exported = _export(out, list(spec.get("formats") or []))
    if exported:
        log.info("take %s: exported %s", spec["name"], ", ".join(exported))
    res["mean_error_mm"] = _evaluate(out, Path(spec["scene"]))
    return res
