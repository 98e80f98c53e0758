"""`stratapose bench kernels`: time the cue kernels against the NumPy reference on synth scenes."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="benchmarks (bench kernels: the cue kernels; bench track: end to end; "
                                     "bench render: video; bench lost: the lost flag against the truth; "
                                     "bench longrun: memory over a long run; bench accuracy: motion takes)",
                       description="Benchmarks. `stratapose bench kernels` times the cue kernels; "
                       "`stratapose bench track` times whole-frame tracking; `stratapose bench render` times "
                       "rendering a take as video; `stratapose bench lost` scores the tracker's lost flag "
                       "against truth-judged loss; `stratapose bench longrun` samples memory and time per frame "
                       "over a long run; `stratapose bench accuracy` tracks every BVH take of a folder.")
    bsub = p.add_subparsers(dest="bench_what", metavar="WHAT")
    k = bsub.add_parser(
        "kernels", help="time the cue kernels on synth scenes",
        description=("Time overlap, edge, edge-dt and colour (each alone and the three cues together) for "
                     "both layers of every person on synth scenes, with the NumPy reference on the same "
                     "work and the machine's random-gather throughput as the limit. Default cases: light "
                     "(1 person, 3 cameras, 500 particles) and heavy (2 people, 5 cameras, 1000 "
                     "particles), 640x480; any of --people/--cameras/--particles/--size makes one custom case. "
                     "With --cue NAME, times that registered cue (built-in or third-party, through the plugin "
                     "protocol) instead: records cues='cue:NAME', whose median_ms is prepare_frame plus evaluate "
                     "of both layers for every person (the frame packed once beforehand, not timed; default "
                     "settings), lookups_per_s the samples the cue counted per second, and three more fields: "
                     "prepare_ms and evaluate_ms (the medians of the two), pack_ms (its pack, untimed in median_ms) and distribution (the cue's); "
                     "speedup_vs_numpy compares with the same cue on the NumPy backend; no limit record."))
    k.add_argument("--case", choices=("light", "heavy", "all"), default="all", help="default cases to run (all)")
    k.add_argument("--people", type=int, choices=(1, 2), help="custom case: number of people")
    k.add_argument("--cameras", type=int, metavar="N", help="custom case: number of cameras")
    k.add_argument("--particles", type=int, metavar="N", help="custom case: particles per person")
    k.add_argument("--size", metavar="WxH", help="custom case: image size (default 640x480)")
    k.add_argument("--backend", choices=("auto", "opencl", "numpy"), default="auto", help="backend to time (auto)")
    k.add_argument("--cue", action="append", metavar="NAME",
                   help="time this registered cue (repeatable; see `stratapose plugins`) instead of the kernels: "
                        "records 'cue:NAME' with the extra fields prepare_ms, evaluate_ms, pack_ms, distribution")
    k.add_argument("--device", metavar="NAME", help="OpenCL device (substring of its name)")
    k.add_argument("--threads", type=int, metavar="N", help="PoCL worker threads")
    k.add_argument("--local-size", type=int, default=32, metavar="N", help="OpenCL work-group size (32)")
    k.add_argument("--repeats", type=int, default=7, metavar="N", help="timed runs per record (7)")
    k.add_argument("--reference-repeats", type=int, default=1, metavar="N",
                   help="timed runs of the NumPy reference per record (1; it is slow)")
    k.add_argument("--no-reference", action="store_true", help="skip the NumPy reference (speedup null)")
    k.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the scenes and particles (0)")
    k.add_argument("--json", action="store_true", help="print one JSON array on stdout (text goes to stderr)")
    tr = bsub.add_parser(
        "track", help="time end-to-end tracking on synth scenes",
        description=("Frames per second of whole-frame tracking (decode, segmentation, maps, kernels, "
                     "sampling) for the light (1 person walking, 3 cameras, 500 particles) and heavy (2 "
                     "people bumping, 5 cameras, 1000 particles each) cases at 640x480, median of repeated "
                     "runs, with the per-stage breakdown and a NumPy-backend baseline in the same process. "
                     "--case recovery: one person walking out of the volume and back (synth --motion exit, "
                     "5 cameras, 500 particles, all 230 frames), re-acquisition included."))
    tr.add_argument("--case", choices=("light", "heavy", "all", "recovery"), default="all",
                    help="cases to run (all: light and heavy; recovery on its own)")
    tr.add_argument("--frames", type=int, default=30, metavar="N", help="frames tracked per run (30)")
    tr.add_argument("--repeats", type=int, default=3, metavar="N", help="timed runs per case (3)")
    tr.add_argument("--backend", choices=("auto", "opencl", "numpy"), default="auto")
    tr.add_argument("--device", metavar="NAME", help="OpenCL device (substring of its name)")
    tr.add_argument("--threads", type=int, metavar="N", help="PoCL worker threads")
    tr.add_argument("--preset", choices=("default", "paper"), default="default")
    tr.add_argument("--config", metavar="FILE", help="tracker.toml")
    tr.add_argument("--reference-frames", type=int, default=3, metavar="N",
                    help="frames of the NumPy baseline run (3; 0 skips it)")
    tr.add_argument("--seed", type=int, default=0, metavar="S")
    tr.add_argument("--json", action="store_true", help="print one JSON array on stdout (text goes to stderr)")
    lr = bsub.add_parser(
        "longrun", help="RSS and per-frame time over a long run (a short take replayed through MemorySource)",
        description="Replays a short synth take through the library API's frame source for many frames and "
                    "samples the resident memory and the seconds per frame every --every frames after a warm-up: "
                    "both should stay flat (RSS within 5 %%). Exit 1 when the RSS is not flat.")
    lr.add_argument("--frames", type=int, default=10_000, metavar="N", help="frames tracked (10000)")
    lr.add_argument("--take-frames", type=int, default=100, metavar="N", help="frames of the replayed take (100)")
    lr.add_argument("--every", type=int, default=100, metavar="N", help="sample every N frames (100)")
    lr.add_argument("--warmup", type=int, default=500, metavar="N", help="frames before the first sample (500)")
    lr.add_argument("--particles", type=int, default=200, metavar="N", help="particles (200)")
    lr.add_argument("--cameras", type=int, default=3, metavar="N", help="cameras (3)")
    lr.add_argument("--backend", choices=("auto", "opencl", "numpy"), default="auto")
    lr.add_argument("--json", action="store_true", help="print the samples and verdicts as JSON")
    rd = bsub.add_parser(
        "render", help="time rendering a take as video",
        description=("Seconds to render a take as video (stratapose render), median of repeated runs, from the "
                     "scene folder to the finished file: the mosaic case is 2 people bumping, 5 cameras, 50 "
                     "frames at 640x480 as one mosaic (target: at most 10 s on the 2-core development machine); "
                     "mosaic-crop the same cropped to the people. The fixture's poses.jsonl is made from the "
                     "scene's ground truth (tracking is not timed). Needs the video extra."))
    rd.add_argument("--case", choices=("mosaic", "mosaic-crop", "all"), default="mosaic",
                    help="cases to run (mosaic)")
    rd.add_argument("--frames", type=int, default=50, metavar="N", help="frames of the take (50)")
    rd.add_argument("--cameras", type=int, default=5, metavar="N", help="cameras (5)")
    rd.add_argument("--size", default="640x480", metavar="WxH", help="camera image size (640x480)")
    rd.add_argument("--repeats", type=int, default=3, metavar="N", help="timed runs per case (3)")
    rd.add_argument("--seed", type=int, default=0, metavar="S")
    rd.add_argument("--json", action="store_true", help="print one JSON array on stdout (text goes to stderr)")
    lo = bsub.add_parser(
        "lost", help="the lost flag's precision and recall against the truth",
        description=("Score tracked runs' lost flag (\"flagged\") against truth-judged loss (\"lost (truth)\": "
                     "a part's joints over 150 mm from the scene's groundtruth.jsonl, as `stratapose evaluate` "
                     "judges it), part by part and frame by frame, the init frame excluded: precision, recall "
                     "and false-alarm rate (flagged but not lost, per part-frame), and the run's mean joint "
                     "error; with several runs, also pooled over all of them."))
    lo.add_argument("pairs", nargs="+", metavar="OUT SCENE", help="a tracker output folder and its scene folder, "
                    "repeated for more runs")
    lo.add_argument("--json", action="store_true", help="print one JSON array on stdout")
    ac = bsub.add_parser(
        "accuracy", help="tracking accuracy on synth renders of every BVH take in a folder",
        description=("Render every BVH take under DIR (recursively) with synth (the first 250 frames at 25 fps, 5 "
                     "cameras), one person each plus two- and three-person mixes of the takes, track each with the "
                     "default config over three seeds and print, per case, the median over seeds of the mean joint "
                     "error, the worst joint, PCK at 50 mm, the longest run of frames a part is lost by the truth "
                     "and the worst person's error (figures as `stratapose evaluate`); writes accuracy.md, "
                     "accuracy.png and accuracy.json (with every seed's values) into -o. Takes held out of every "
                     "tuning (the Bandai kick, dance-short and bye, CMU 131_03) are reported in their own section. "
                     "Scenes and runs are cached under --work and reused; --force redoes them. See docs/motion.md."))
    ac.add_argument("folder", metavar="DIR", help="folder of BVH takes (searched recursively for *.bvh)")
    ac.add_argument("--quick", action="store_true",
                    help="a subset for iteration: the Bandai punch and walk (else the first two takes), their "
                         "two-person mix, 60 frames, one seed")
    ac.add_argument("--seeds", type=int, metavar="N", help="tracking seeds 0..N-1 (3; --quick: 1)")
    ac.add_argument("--frames", type=int, metavar="N", help="frames per take (250; --quick: 60)")
    ac.add_argument("--model-error", metavar="L,R,J",
                    help="render with a mismatched tracking model (as synth --model-error), e.g. 0.03,0.10,0.02")
    ac.add_argument("--singles", action="store_true", help="one-person cases only (no mixes)")
    ac.add_argument("--config", metavar="FILE", help="tracker.toml (default: the default config)")
    ac.add_argument("--particles", type=int, metavar="N", help=argparse.SUPPRESS)  # tests: small runs
    ac.add_argument("-o", "--out", default="accuracy-report", metavar="REPORT_DIR",
                    help="folder for accuracy.md, accuracy.png, accuracy.json (default ./accuracy-report)")
    ac.add_argument("--work", metavar="DIR", help="cache of scenes and runs (default REPORT_DIR/work)")
    ac.add_argument("--force", action="store_true", help="redo cached scenes and runs")
    ac.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    return p


def _run_accuracy(args: argparse.Namespace) -> int:
    from pathlib import Path

    from stratapose.bench.accuracy import run_accuracy_bench
    from stratapose.bench.accuracy_report import format_table, write_report

    out = Path(args.out)
    report = run_accuracy_bench(args.folder, quick=args.quick, seeds=args.seeds, frames=args.frames,
                                model_error=args.model_error, work=Path(args.work) if args.work else out / "work",
                                config=args.config, particles=args.particles, force=args.force,
                                singles_only=args.singles, log=lambda m: print(m, file=sys.stderr, flush=True))
    paths = write_report(report, out)
    print(json.dumps(report, indent=1) if args.json else format_table(report))
    print(f"wrote {paths['markdown']}, {paths['png']}, {paths['json']}", file=sys.stderr)
    return 0


def _run_render(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from stratapose.bench.render import MOSAIC, MOSAIC_CROP, format_records, run_render_bench
    from stratapose.commands.synth import parse_size
    from stratapose.render.video import require_av

    if args.frames < 2 or args.repeats < 1 or not 1 <= args.cameras <= 16:
        raise InputError("--frames must be >= 2, --repeats >= 1, --cameras 1..16")
    size = parse_size(args.size)
    require_av()
    cases = {"mosaic": [MOSAIC], "mosaic-crop": [MOSAIC_CROP], "all": [MOSAIC, MOSAIC_CROP]}[args.case]
    custom = (args.frames, args.cameras, size) != (MOSAIC.frames, MOSAIC.cameras, MOSAIC.size)
    cases = [replace(c, frames=args.frames, cameras=args.cameras, size=size,
                     name=c.name + ("-custom" if custom else "")) for c in cases]
    records = run_render_bench(cases, repeats=args.repeats, seed=args.seed,
                               log=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(records, indent=1))
    else:
        print(format_records(records))
    return 0


def _run_lost(args: argparse.Namespace) -> int:
    from stratapose.bench.lost import format_rows, run_lost_bench

    if len(args.pairs) % 2:
        raise InputError(f"bench lost: give OUT SCENE pairs, got {len(args.pairs)} paths: {args.pairs}")
    rows = run_lost_bench(list(zip(args.pairs[::2], args.pairs[1::2])))
    print(json.dumps(rows, indent=1) if args.json else format_rows(rows))
    return 0


def _run_longrun(args: argparse.Namespace) -> int:
    from stratapose.bench.longrun import format_longrun, run_longrun

    if args.every < 1 or args.take_frames < 2 or args.warmup < 0 or args.particles < 2 or args.cameras < 2:
        raise InputError("--every >= 1, --take-frames >= 2, --warmup >= 0, --particles >= 2, --cameras >= 2")
    if args.frames < args.warmup + 4 * args.every:
        raise InputError(f"--frames must be at least --warmup + 4 x --every ({args.warmup + 4 * args.every})")
    r = run_longrun(args.frames, args.take_frames, args.every, args.warmup, args.particles, args.cameras,
                    backend=args.backend, log=lambda m: print(m, file=sys.stderr, flush=True))
    print(json.dumps(r, indent=1) if args.json else format_longrun(r))
    return 0 if r["rss_flat"] else 1


def _run_track(args: argparse.Namespace) -> int:
    from stratapose.bench.track import HEAVY, LIGHT, RECOVERY, format_records, run_track_bench

    if args.frames < 2 or args.repeats < 1 or args.reference_frames < 0:
        raise InputError("--frames must be >= 2, --repeats >= 1, --reference-frames >= 0")
    cases = {"light": [LIGHT], "heavy": [HEAVY], "all": [LIGHT, HEAVY], "recovery": [RECOVERY]}[args.case]
    records = run_track_bench(cases, frames=args.frames, repeats=args.repeats, backend=args.backend,
                              device=args.device, threads=args.threads, seed=args.seed,
                              reference_frames=args.reference_frames, preset=args.preset, config=args.config,
                              log=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(records, indent=1))
    else:
        print(format_records(records))
    return 0


def _cases(args):
    from stratapose.bench.kernels import HEAVY, LIGHT, Case
    from stratapose.commands.synth import parse_size

    custom = any(v is not None for v in (args.people, args.cameras, args.particles, args.size))
    if custom:
        base = HEAVY
        size = parse_size(args.size) if args.size else base.size
        case = Case("custom", args.people or base.people, args.cameras or base.cameras,
                    args.particles or base.particles, size)
        if case.cameras < 1 or case.cameras > 16:
            raise InputError(f"--cameras must be 1..16, got {case.cameras}")
        if case.particles < 1:
            raise InputError(f"--particles must be at least 1, got {case.particles}")
        return [case]
    return {"light": [LIGHT], "heavy": [HEAVY], "all": [LIGHT, HEAVY]}[args.case]


def run(args: argparse.Namespace) -> int:
    what = getattr(args, "bench_what", None)
    if what == "track":
        return _run_track(args)
    if what == "render":
        return _run_render(args)
    if what == "lost":
        return _run_lost(args)
    if what == "longrun":
        return _run_longrun(args)
    if what == "accuracy":
        return _run_accuracy(args)
    if what != "kernels":
        print("stratapose bench: say what to benchmark: `stratapose bench kernels`, `stratapose bench track`, "
              "`stratapose bench render`, `stratapose bench lost`, `stratapose bench longrun` or `stratapose bench "
              "accuracy`", file=sys.stderr)
        return 2
    if args.repeats < 1 or args.reference_repeats < 1:
        raise InputError("--repeats and --reference-repeats must be at least 1")
    if not 1 <= args.local_size <= 1024:
        raise InputError(f"--local-size must be 1..1024, got {args.local_size}")
    from stratapose.backends.factory import make_backend
    from stratapose.bench.kernels import format_table, run_bench, run_cue_bench

    cases = _cases(args)
    registry = None
    if args.cue:
        from stratapose.plugin.registry import load_registry

        registry = load_registry()
        for name in args.cue:
            registry.cue(name)  # an unknown name fails here, naming the known ones

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    backend = make_backend(args.backend, device=args.device, threads=args.threads, local_size=args.local_size)
    reference = None
    if not args.no_reference:
        reference = backend if backend.name == "numpy" else make_backend("numpy")
    log(f"backend {backend.name} ({backend.device})")
    if registry is not None:
        records = run_cue_bench(cases, list(dict.fromkeys(args.cue)), registry, backend, reference, args.repeats,
                                args.reference_repeats, np.random.default_rng(args.seed), args.seed, log)
    else:
        records = run_bench(cases, backend, reference, args.repeats, args.reference_repeats,
                            np.random.default_rng(args.seed), args.seed, log)
    if args.json:
        print(json.dumps(records, indent=1))
    else:
        print(format_table(records))
    return 0
