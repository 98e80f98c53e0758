"""The batch driver: takes to specs, the local pool or the cluster, one retry, the summary.

Re-running a batch skips finished takes, resumes interrupted ones (see
:mod:`stratapose.batch.take`) and retries, once, a take that failed with exit code 1 or lost
its worker; bad input (exit 2) is never retried.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import Any

from stratapose.batch.manifest import Take
from stratapose.errors import InputError

log = logging.getLogger("stratapose.batch")

__all__ = ["run_batch", "specs_for"]


def specs_for(takes: list[Take], out: Path, *, formats: list[str], backend: str, particles: int | None,
              threads: int | None) -> list[dict[str, Any]]:
    """The worker specs of ``takes`` (plain, picklable dicts)."""
    return [{"name": t.name, "scene": str(Path(t.scene).resolve()),
             "config": str(Path(t.config).resolve()) if t.config else None, "overrides": t.overrides,
             "seed": t.seed, "out": str((out / t.name).resolve()), "formats": list(formats), "backend": backend,
             "threads": threads, "particles": particles, "attempt": 1} for t in takes]


def _lines(path: Path) -> int:
    try:
        with open(path, "rb") as fh:
            return fh.read().count(b"\n")
    except OSError:
        return 0


def run_batch(takes: list[Take], out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              formats: list[str] | None = None, backend: str = "auto", particles: int | None = None,
              progress: bool = True) -> list[dict[str, Any]]:
    """Track every take into ``out/<take>/``; write ``out/summary.csv`` and ``out/summary.md``.

    Parameters
    ----------
    takes : from :func:`stratapose.batch.manifest.read_takes`.
    workers : local processes at a time (default: one per core, at most one per take); the
        PoCL threads of the machine are divided between them.
    scheduler : a Dask scheduler address (``tcp://host:8786``): run on that cluster instead.
    formats : export formats (``stratapose export``) written into ``out/<take>/<format>/``.

    Returns
    -------
    One result per take, in the order of ``takes`` (see :mod:`stratapose.batch.take`).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {workers}")
    cores = os.cpu_count() or 1
    n = workers or max(1, min(len(takes), cores))
    threads = None if scheduler else max(1, cores // n)
    out.mkdir(parents=True, exist_ok=True)
    specs = specs_for(takes, out, formats=formats or [], backend=backend, particles=particles, threads=threads)
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(specs), unit="take", desc="batch")

    def tick() -> None:
        if bar is not None:
            bar.set_postfix(frames=sum(_lines(Path(s["out"]) / "poses.jsonl") for s in specs), refresh=True)

    def done(result: dict) -> None:
        log.info("take %s: %s%s", result["take"], result["state"],
                 f" ({result['message']})" if result.get("message") else "")
        if bar is not None and (result["state"] in ("done", "skipped") or result.get("exit_code") == 2
                                or result.get("attempt", 1) > 1):
            bar.update(1)

    def execute(batch: list[dict]) -> list[dict]:
        if scheduler:
            from stratapose.batch.cluster import run_dask

            return run_dask(batch, scheduler, done, tick)
        from stratapose.batch.local import run_local

        return run_local(batch, n, done, tick)

    try:
        first = {r["take"]: r for r in execute(specs)}
        retry = [dict(s, attempt=2) for s in specs
                 if first[s["name"]]["state"] == "lost" or (first[s["name"]]["state"] == "failed"
                                                            and first[s["name"]]["exit_code"] == 1)]
        if retry:
            log.info("retrying once: %s", ", ".join(s["name"] for s in retry))
            for r in execute(retry):
                r["message"] = (f"retried after: {first[r['take']]['message']}"
                                + (f"; {r['message']}" if r.get("message") else ""))
                first[r["take"]] = r
    finally:
        if bar is not None:
            bar.close()
    results = [first[s["name"]] for s in specs]
    for r in results:
        r["attempts"] = r.get("attempt", 1)
    from stratapose.batch.summary import write_summary

    write_summary(out, results)
    return results
