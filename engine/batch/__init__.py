"""Batch tracking of many takes (``stratapose batch``): a manifest of takes
(:mod:`~stratapose.batch.manifest`), one take in a worker (:mod:`~stratapose.batch.take`), a
local pool of spawned processes (:mod:`~stratapose.batch.local`) or a Dask distributed cluster
(:mod:`~stratapose.batch.cluster`), and the summary (:mod:`~stratapose.batch.summary`).
docs/batch.md describes the manifest, the states and running on a cluster.
"""

from __future__ import annotations

__all__ = ["run_batch"]


def __getattr__(name: str):
    if name == "run_batch":
        from stratapose.batch.driver import run_batch

        return run_batch
    raise AttributeError(name)
