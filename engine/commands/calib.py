"""`stratapose calib show CALIB... [-o plan.png]` and `stratapose calib convert CALIB... -o OUT.toml`:
look at a calibration (:mod:`stratapose.cameras.survey`) or convert it to anipose TOML."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from stratapose.errors import InputError


def _common(p: argparse.ArgumentParser) -> None:
    from stratapose.cameras.calibration.load import FORMATS

    p.add_argument("calib", nargs="+", metavar="CALIB",
                   help="calibration file(s): one file, intri.yml + extri.yml, or one file per camera")
    p.add_argument("--format", dest="fmt", choices=FORMATS, default=None, help="calibration format (default: detected)")
    p.add_argument("--size", default=None, metavar="WxH",
                   help="image size for formats that do not store it (bouguet .cal; opencv, easymocap files without one)")
    p.add_argument("--units", choices=("m", "cm", "mm"), default=None,
                   help="unit of the translations of opencv files (default m)")


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "calib",
        help="show a calibration (cameras, plan of the rig) or convert it to anipose TOML",
        description="Read a calibration in any supported format and print its cameras and draw a "
                    "plan of the rig (show), or write it as anipose TOML (convert).",
    )
    calib_sub = p.add_subparsers(dest="calib_command", metavar="ACTION")
    show = calib_sub.add_parser("show", help="print every camera and optionally draw a plan of the rig",
                                description="Print each camera (size, focal lengths, principal point, distortion, "
                                            "position, viewing direction, distances) and with -o write a PNG plan "
                                            "of the rig seen from above.")
    _common(show)
    show.add_argument("--up", default="auto", choices=("auto", "+x", "-x", "+y", "-y", "+z", "-z"),
                      help="the world's up axis (default: detected from the cameras, else +z)")
    show.add_argument("-o", "--output", default=None, metavar="PLAN.png", help="write a plan of the rig")
    convert = calib_sub.add_parser("convert", help="write the calibration as anipose TOML",
                                   description="Read a calibration and write it as anipose / Pose2Sim TOML (metres).")
    _common(convert)
    convert.add_argument("-o", "--output", required=True, metavar="OUT.toml", help="the TOML file to write")
    p.set_defaults(_calib_parser=p)
    return p


def parse_size(text: str | None) -> tuple[int, int] | None:
    """``"640x480"`` -> (640, 480); None stays None; anything else is an :class:`InputError`."""
    if text is None:
        return None
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) <= 0 or int(m.group(2)) <= 0:
        raise InputError(f"--size {text!r}: expected WxH in pixels, e.g. 640x480")
    return int(m.group(1)), int(m.group(2))


def _load(args: argparse.Namespace):
    from stratapose.cameras.calibration.load import load_calibration

    return load_calibration(args.calib, args.fmt, size=parse_size(args.size), units=args.units)


def _numbers(values, digits: int = 4) -> str:
    return " ".join(f"{float(v):.{digits}g}" for v in values)


def _show(args: argparse.Namespace) -> int:
    from stratapose.cameras.survey import camera_facts, detect_up, write_plan

    rig = _load(args)
    if args.up == "auto":
        up, how = detect_up(rig)
    else:
        up, how = args.up, "given"
    facts = camera_facts(rig, up)
    centre = np.mean([f.position for f in facts], axis=0)
    source = args.calib[0] if len(args.calib) == 1 else f"{args.calib[0]} and {len(args.calib) - 1} more file(s)"
    print(f"{len(rig)} camera{'s' if len(rig) != 1 else ''} in {source}; up {up} ({how}); "
          f"rig centre ({_numbers(centre)}) m")
    for f in facts:
        tilt = f"{abs(f.elevation):.1f} deg {'below' if f.elevation < 0 else 'above'} horizontal"
        print(f"{f.name}: {f.size[0]}x{f.size[1]} px, f {f.focal[0]:.2f} {f.focal[1]:.2f}, "
              f"c {f.principal[0]:.2f} {f.principal[1]:.2f}, dist (k1 k2 p1 p2 k3) {_numbers(f.dist)}")
        others = "-" if np.isnan(f.to_others) else f"{f.to_others:.3f} m"
        print(f"  at ({_numbers(f.position)}) m, looking ({_numbers(f.direction, 3)}) {tilt}; "
              f"{f.to_centre:.3f} m from the rig centre, {others} from the others' mean")
    if args.output is not None:
        img = write_plan(rig, up, args.output)
        print(f"wrote {args.output} ({img.shape[1]}x{img.shape[0]}, plan seen from {up})")
    return 0


def _convert(args: argparse.Namespace) -> int:
    from stratapose.cameras.calibration.anipose import write_anipose

    out = Path(args.output)
    if out.suffix.lower() != ".toml":
        raise InputError(f"-o {out}: anipose calibrations are .toml files, got {out.suffix or 'no suffix'!r}")
    rig = _load(args)
    write_anipose(rig, out)
    print(f"wrote {out} (anipose TOML, {len(rig)} cameras: {', '.join(rig.names)})")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.calib_command == "show":
        return _show(args)
    if args.calib_command == "convert":
        return _convert(args)
    args._calib_parser.print_help(sys.stderr)
    return 2
