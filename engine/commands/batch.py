"""`stratapose batch TAKES... -o OUT`: track many takes on a local process pool or a Dask cluster."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "batch", help="track many takes (scene folders or a manifest) into OUT/<take>/ with a summary",
        description="Validate, track, export and evaluate every take into OUT/<take>/ (its own take.log), "
                    "then write OUT/summary.csv and OUT/summary.md. Re-running skips finished takes, resumes "
                    "interrupted ones and retries once a take that failed with exit 1 or lost its worker. "
                    "Exit 0 when every take is done or skipped, 1 when any failed. See docs/batch.md.")
    p.add_argument("takes", nargs="+", metavar="TAKES", help="scene folders and/or manifest .toml files")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output folder (one subfolder per take)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: one per core, at most one per take)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a Dask scheduler (tcp://host:8786): run the takes on that cluster (extra 'cluster')")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="tracker.toml for every take (wins over the manifest)")
    p.add_argument("--export", default=None, metavar="FORMATS",
                   help="comma-separated export formats per take (bvh,trc,c3d,csv,npz), as `stratapose export`")
    p.add_argument("--particles", type=int, default=None, metavar="N", help="particles per person for every take")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.batch.driver import run_batch
    from stratapose.batch.manifest import read_takes
    from stratapose.errors import InputError
    from stratapose.export.run import FORMATS

    formats: list[str] = []
    if args.export:
        formats = [f.strip() for f in args.export.split(",") if f.strip()]
        bad = [f for f in formats if f not in FORMATS]
        if bad or not formats:
            raise InputError(f"--export {args.export}: unknown format {', '.join(bad) or '(none)'}; expected some of "
                             f"{','.join(FORMATS)}")
    if args.particles is not None and args.particles < 2:
        raise InputError(f"--particles must be at least 2, got {args.particles}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {args.workers}")
    if args.config is not None:
        from stratapose.tracking.config import load_config

        load_config(args.config)  # a bad --config fails the batch, not every take
    takes = read_takes(args.takes, args.config)
    results = run_batch(takes, args.out, workers=args.workers, scheduler=args.scheduler, formats=formats,
                        backend=args.backend, particles=args.particles, progress=not args.no_progress)
    width = max(len(r["take"]) for r in results)
    for r in results:
        extra = f"  {r['message']}" if r.get("message") else ""
        err = f"  {r['mean_error_mm']:.1f} mm" if r.get("mean_error_mm") is not None else ""
        print(f"{r['take']:<{width}}  {r['state']:<8} {r['frames']:>6} frames{err}{extra}")
    print(f"summary: {args.out}/summary.csv, {args.out}/summary.md", file=sys.stderr)
    return 0 if all(r["state"] in ("done", "skipped") for r in results) else 1
