"""`stratapose demo`: the built-in demo on a synthetic two-person studio take.

Until the tracker exists this synthesises the demo scene (two people bumping,
seen by five cameras), validates it and writes its contact sheet; later issues
make it track and evaluate as well.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from stratapose.errors import InputError

MARKER = ".stratapose-demo"


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "demo",
        help="synthesise the two-person demo scene and write its contact sheet",
        description="Synthesise a short two-person bump take (5 cameras, 640x480), validate it "
        "and write a contact sheet with the ground-truth skeletons.",
    )
    p.add_argument("-o", "--out", default="stratapose-demo", metavar="DIR",
                   help="output folder (default ./stratapose-demo; a previous demo there is replaced)")
    p.add_argument("--num-frames", type=int, default=40, metavar="F", help="frames to synthesise (default 40)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _prepare(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise InputError(f"{out}: exists and is not a folder")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise InputError(f"{out}: folder is not empty and was not written by 'stratapose demo'; "
                             "choose another with -o")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / MARKER).write_text("written by stratapose demo; replaced by the next demo run\n")


def run(args: argparse.Namespace) -> int:
    from stratapose.cli import build_parser

    out = Path(args.out)
    _prepare(out)
    scene = out / "scene"
    sheet = out / "sheet.png"
    parser = build_parser()

    def call(argv: list[str]) -> None:
        sub = parser.parse_args(argv)
        code = sub._run(sub)
        if code:
            raise InputError(f"'stratapose {' '.join(argv)}' exited with {code}")

    progress = ["--no-progress"] if args.no_progress else []
    t0 = time.perf_counter()
    call(["synth", str(scene), "--people", "2", "--motion", "bump", "--num-frames", str(args.num_frames),
          "--seed", str(args.seed), "--force", *progress])
    t1 = time.perf_counter()
    call(["validate", str(scene)])
    mid = args.num_frames // 2
    call(["show", str(scene), "--frame", str(mid), "-o", str(sheet)])
    t2 = time.perf_counter()
    print()
    print("stratapose demo")
    print(f"  scene:         {scene}  ({args.num_frames} frames, 2 people, 5 cameras; synthesised in {t1 - t0:.1f} s)")
    print(f"  contact sheet: {sheet}  (frame {mid}, ground-truth skeletons; {t2 - t1:.1f} s)")
    print("  tracking is not built yet: the demo will track and evaluate this scene once it is")
    return 0
