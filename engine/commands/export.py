"""`stratapose export OUT --format bvh|trc|c3d|csv|npz`: a tracker run for other tools.

Formats, axes, units and every choice: docs/export.md and :mod:`stratapose.export`.
"""

from __future__ import annotations

import argparse

FORMAT_HELP = ("bvh: one file per person (Blender, MotionBuilder; Y-up, cm); trc: OpenSim / Pose2Sim markers "
               "(Y-up, m); c3d: biomechanics points (Z-up, mm); csv: one row per frame and person; npz: NumPy "
               "arrays (csv, npz: the scene's world frame, m)")


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export", help="write a tracker run as BVH, TRC, C3D, CSV or NPZ",
        description="Write the joints of OUT/poses.jsonl (with the body dimensions run.json recorded) as files "
                    "animation and biomechanics tools open. " + FORMAT_HELP + ". poses.jsonl is never changed.",
    )
    p.add_argument("out", metavar="OUT", help="tracker output folder (poses.jsonl, run.json)")
    p.add_argument("--format", required=True, choices=("bvh", "trc", "c3d", "csv", "npz"), help=FORMAT_HELP)
    p.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="folder to write (default OUT/<format>); must be new or empty unless --force")
    p.add_argument("--person", default=None, metavar="ID", help="only this person (default: everyone)")
    p.add_argument("--frames", default=None, metavar="A:B", help="inclusive scene frames (default: the whole run)")
    p.add_argument("--smooth", type=float, default=None, metavar="HZ",
                   help="zero-phase Butterworth low-pass of the joint tracks at HZ (below fps/2); gaps not bridged")
    p.add_argument("--up", default=None, choices=("y", "z"), help="the export's up axis (default: per format)")
    p.add_argument("--units", default=None, choices=("m", "cm", "mm"), help="length unit (default: per format)")
    p.add_argument("--scene", default=None, metavar="SCENE",
                   help="scene folder, only for runs whose run.json predates recorded body dimensions")
    p.add_argument("--force", action="store_true", help="write into an existing folder, replacing its files")
    return p


def run(args: argparse.Namespace) -> int:
    from stratapose.export.run import export_run

    files = export_run(args.out, args.format, args.output, person=args.person, frames=args.frames,
                       smooth_hz=args.smooth, up=args.up, units=args.units, scene=args.scene, force=args.force)
    print(f"stratapose export: wrote {len(files)} file{'s' if len(files) != 1 else ''} to {files[0].parent}")
    for path in files:
        print(f"  {path.name}")
    return 0
