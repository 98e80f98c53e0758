"""Takes on a Dask distributed cluster (``stratapose batch --scheduler ADDRESS``).

Needs the ``cluster`` extra (``pip install "stratapose[cluster]"``). Each take is one task
running :func:`stratapose.batch.take.run_take` on a worker; the scene folders and OUT must be
on a file system every worker sees, at the same paths. Dask itself reruns a task whose worker
died (up to its ``allowed-failures``); the take then resumes from its checkpoint on the same
host, or starts over elsewhere (the summary says so). A task that still fails
(``KilledWorker``, a lost connection) comes back as state ``lost`` for the driver to retry.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from typing import Any

from stratapose.errors import InputError

__all__ = ["run_dask"]


def _client(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install \"stratapose[cluster]\"") from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler {address}: cannot connect to the Dask scheduler ({exc})") from None


def run_dask(specs: list[dict[str, Any]], address: str, done: Callable[[dict], None],
             tick: Callable[[], None] | None = None) -> list[dict[str, Any]]:
    """Submit every spec to the scheduler at ``address``; ``done(result)`` as each finishes."""
    from distributed import as_completed

    from stratapose.batch.local import _lost
    from stratapose.batch.take import run_take

    client = _client(address)
    results: list[dict[str, Any]] = []
    try:
        futures = {client.submit(run_take, spec, key=f"stratapose-take-{spec['name']}-{uuid.uuid4().hex[:8]}",
                                 pure=False): spec for spec in specs}
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # KilledWorker, CommClosedError, a cancelled task
                result = _lost(spec, None)
                result["message"] = f"worker lost ({type(exc).__name__}: {exc})"
            results.append(result)
            done(result)
            if tick is not None:
                tick()
    finally:
        client.close()
    return results
