"""The local pool: one spawned process per take, at most ``workers`` at a time.

A process per take (not a shared pool) so that a worker killed mid-take loses only that take's
attempt: its output stays resumable and the driver retries it. The process id of each take's
worker is written to ``OUT/<take>/worker.pid`` while it runs.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["run_local"]


def _child(spec: dict[str, Any]) -> None:
    from stratapose.batch.take import run_take

    result = run_take(spec)
    sys.exit(int(result["exit_code"]))


def _lost(spec: dict, code: int | None) -> dict[str, Any]:
    how = f"killed by signal {-code}" if code is not None and code < 0 else f"exited with {code} and no result"
    return {"take": spec["name"], "scene": str(spec["scene"]), "state": "lost", "exit_code": 1, "frames": 0,
            "fps": None, "message": f"worker lost ({how})", "mean_error_mm": None, "resumed": False,
            "host": None, "attempt": spec.get("attempt", 1), "seconds": None}


def run_local(specs: list[dict[str, Any]], workers: int, done: Callable[[dict], None],
              tick: Callable[[], None] | None = None, poll: float = 0.2) -> list[dict[str, Any]]:
    """Run every spec in a spawned process, ``workers`` at a time; ``done(result)`` as each
    finishes (in completion order), ``tick()`` between polls. Returns the results."""
    ctx = multiprocessing.get_context("spawn")
    pending = list(specs)
    running: dict[str, tuple[Any, dict]] = {}
    results: list[dict[str, Any]] = []
    while pending or running:
        while pending and len(running) < workers:
            spec = pending.pop(0)
            out = Path(spec["out"])
            out.mkdir(parents=True, exist_ok=True)
            try:
                (out / "result.json").unlink()
            except FileNotFoundError:
                pass
            proc = ctx.Process(target=_child, args=(spec,), name=f"stratapose-take-{spec['name']}")
            proc.start()
            (out / "worker.pid").write_text(f"{proc.pid}\n")
            running[spec["name"]] = (proc, spec)
        time.sleep(poll)
        if tick is not None:
            tick()
        for name in list(running):
            proc, spec = running[name]
            if proc.exitcode is None:
                continue
            proc.join()
            out = Path(spec["out"])
            try:
                result = json.loads((out / "result.json").read_text())
            except (OSError, ValueError):
                result = _lost(spec, proc.exitcode)
            if proc.exitcode is not None and proc.exitcode < 0:
                result = _lost(spec, proc.exitcode)
            try:
                os.unlink(out / "worker.pid")
            except FileNotFoundError:
                pass
            del running[name]
            results.append(result)
            done(result)
    return results
