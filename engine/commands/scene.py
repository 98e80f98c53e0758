"""`stratapose scene new DIR --calibration FILE... --frames PATTERN ...`: a scene folder around
existing recordings (:mod:`stratapose.scene.new`), validated and summarised."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("scene", help="make scene folders (scene new)",
                       description="Scene folder tools. `scene new` writes a scene folder around existing "
                                   "recordings.")
    inner = p.add_subparsers(dest="scene_command", metavar="SUBCOMMAND")
    n = inner.add_parser(
        "new", help="write a scene folder around existing recordings",
        description="Write DIR/scene.toml (paths to the recordings and the calibration, relative to DIR; "
                    "nothing is copied) and DIR/people/<id>.toml, then validate the scene and print a summary "
                    "and the next commands. Patterns: {camera} (calibration name), {index} / {index1} (0- / "
                    "1-based position in the calibration), {frame} or {frame:04d} (frame number, parsed from "
                    "the file names). init.json is not written.")
    n.add_argument("dir", metavar="DIR", help="scene folder to write")
    n.add_argument("--calibration", nargs="+", required=True, metavar="FILE", help="calibration file(s)")
    n.add_argument("--frames", required=True, metavar="PATTERN",
                   help='every camera\'s frames, e.g. "rec/CAM{index1}/image{frame:04d}.bmp", '
                        '"rec/videos/cam{index1:02d}.mp4" or "rec/{camera}.png" (one frame)')
    n.add_argument("--masks", default=None, metavar="PATTERN",
                   help="every camera's masks (0 background, 1..P people, other values a person, unlabelled)")
    g = n.add_mutually_exclusive_group()
    g.add_argument("--people", type=int, default=None, metavar="N", help="N people, ids person1..personN (default 1)")
    g.add_argument("--person", nargs="+", action="extend", default=None, metavar="ID", help="person ids, in order")
    n.add_argument("--height", nargs="+", type=float, default=[], metavar="H",
                   help="height in metres, one for everyone or one per person (default 1.75)")
    n.add_argument("--fps", type=float, default=None, metavar="R", help="frame rate (default: the video's, else 25)")
    n.add_argument("--format", default=None, metavar="F", help="calibration format (detected when absent)")
    n.add_argument("--up", default="+z", metavar="AXIS", help="the world's up axis: +x -x +y -y +z -z (default +z)")
    n.add_argument("--size-policy", default="error", choices=("error", "pad"),
                   help="images smaller than the calibration: error, or pad at the right/bottom")
    n.add_argument("--force", action="store_true", help="overwrite an existing scene.toml and person files")
    p.set_defaults(_scene_parser=p)
    return p


def run(args: argparse.Namespace) -> int:
    if getattr(args, "scene_command", None) != "new":
        args._scene_parser.print_help(sys.stderr)
        return 2
    from stratapose.errors import SceneError
    from stratapose.scene.load import load_scene
    from stratapose.scene.new import person_ids, write_scene_folder
    from stratapose.scene.sources import frame_ranges

    ids = person_ids(args.people, args.person)
    toml = write_scene_folder(args.dir, args.calibration, args.frames, masks=args.masks, people=ids,
                              heights=args.height, fps=args.fps, calibration_format=args.format, up=args.up,
                              size_policy=args.size_policy, force=args.force)
    print(f"wrote {toml} and {len(ids)} person file{'s' if len(ids) != 1 else ''} in {toml.parent / 'people'}")
    try:
        scene = load_scene(args.dir)
    except SceneError as exc:
        for problem in exc.problems:
            print(problem)
        n = len(exc.problems)
        print(f"stratapose scene new: {toml} written, but the scene has {n} problem{'s' if n != 1 else ''}; "
              f"edit it and run `stratapose validate {args.dir}`", file=sys.stderr)
        return 2
    gaps = "" if scene.contiguous else " (not contiguous: track needs contiguous frames)"
    print(f"scene {scene.name!r}: OK")
    print(f"  cameras      {len(scene.rig)}: {', '.join(scene.rig.names)}")
    for name, src in scene.sources.items():
        size = f", {src.size[0]}x{src.size[1]}" if src.size else ""
        print(f"    {name}: {len(src.frames)} frame{'s' if len(src.frames) != 1 else ''} found "
              f"({frame_ranges(src.frames)}{size}) in {src.path}")
    print(f"  frames       {frame_ranges(scene.frames)} ({len(scene.frames)} in every camera, {scene.fps:g} fps){gaps}")
    print(f"  people       {len(scene.people)}: " + ", ".join(
        f"{p.id} ({p.person.height:g} m)" for p in scene.people))
    print(f"  segmentation {scene.segmentation.method}")
    first = scene.frames[0]
    print("next:")
    print(f"  stratapose show {args.dir} --frame {first} -o sheet.png    (look at every view)")
    print(f"  stratapose init {args.dir}    (write init.json, the start pose)")
    print(f"  stratapose track {args.dir} -o OUT    (once init.json exists)")
    return 0
