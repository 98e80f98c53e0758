"""`stratapose init SCENE [--frame K] [-o FILE]`: the start pose of every person, found in the
silhouettes (:mod:`stratapose.tracking.init_search`), written as init.json with a contact
sheet to check it."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "init", help="find every person's start pose in the silhouettes; writes init.json and a sheet",
        description="Find each person of scene.toml in the silhouettes of one frame (the visual hull's floor "
                    "plan; blobs matched to the people by the heights of their person files and, where "
                    "people/<id>.colour.npz exist, by colour) and search each "
                    "pose with the tracker's own cues (wide priors over position, heading and limbs, annealed "
                    "on that frame). Writes the frame object (all 15 joints of every person) as init.json and "
                    "a contact sheet with the skeletons found. Never reads init.json or groundtruth.jsonl.")
    p.add_argument("scene", metavar="SCENE", help="scene folder")
    p.add_argument("--frame", type=int, default=None, metavar="K", help="scene frame (default: the first)")
    p.add_argument("-o", "--output", default=None, metavar="FILE", help="where to write (default SCENE/init.json)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--sheet", default=None, metavar="PNG",
                   help="contact sheet to check the result (default: beside the output, <name>-sheet.png)")
    p.add_argument("--config", default=None, metavar="FILE", help="tracker.toml (its body model and cues are used)")
    p.add_argument("--method", default="hull-search", metavar="NAME",
                   help="the initialiser (a plugin kind; built-in: hull-search)")
    p.add_argument("--particles", type=int, default=None, metavar="N",
                   help="hull-search: search particles per person (600)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--from", dest="source", default=None, metavar="FILE",
                   help="import the start pose instead of searching: a TRC file (Pose2Sim, OpenSim) or a file of "
                        "frame objects (poses.jsonl, init.json)")
    p.add_argument("--axes", default="x,y,z", metavar="A,B,C",
                   help="with a TRC: world axes in the file's, e.g. z,x,y for world = (Z, X, Y) of the file "
                        "(a leading - flips one; default x,y,z)")
    p.add_argument("--markers", default="auto", metavar="SET",
                   help="with a TRC: the marker set, auto | body25 | coco | halpe | stratapose (default auto)")
    p.add_argument("--person", default=None, metavar="ID", help="with a TRC: the scene person it is (default: the "
                                                                 "only one)")
    p.add_argument("--trc-first-frame", type=int, default=None, metavar="N",
                   help="with a TRC: its Frame# of scene frame 0 (default: its first Frame#)")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    p.add_argument("--device", default=None, metavar="NAME", help="OpenCL device (substring of its name)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="PoCL worker threads")
    return p


def _write(scene, obj: dict, out: Path, sheet: Path) -> None:
    """init.json (atomically) and the contact sheet with its skeletons."""
    import cv2

    from stratapose.evaluation.sheet import contact_sheet
    from stratapose.scene.reader import FrameReader

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")
    tmp.replace(out)
    frame = obj["frame"]
    with FrameReader(scene) as reader:
        images = reader.read(frame)
    image = contact_sheet(images, list(scene.rig), truth=obj, title=f"{scene.name} frame {frame}: init (check every "
                                                                    "person)", truth_label="start pose (init.json)")
    sheet.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(sheet), image):
        raise InputError(f"--sheet {sheet}: could not write the image")


def _imported(args: argparse.Namespace, scene, out: Path, sheet: Path) -> int:
    """``--from FILE``: a TRC's row or a frame object's line as the start pose."""
    from stratapose.tracking.init_import import start_pose_from_frame_objects, start_pose_from_trc

    source = Path(args.source)
    if not source.is_file():
        raise InputError(f"--from {source}: file not found")
    frame = scene.frames[0] if args.frame is None else args.frame
    if frame not in scene.frames:
        raise InputError(f"--frame {frame}: not a frame of the scene")
    ids = [p.id for p in scene.people]
    if source.suffix.lower() == ".trc":
        person = args.person if args.person is not None else (ids[0] if len(ids) == 1 else None)
        if person is None or person not in ids:
            raise InputError(f"--person: give the scene person the TRC's markers belong to (one of {', '.join(ids)})")
        if len(ids) > 1:
            raise InputError(f"--from {source}: a TRC holds one person; the scene has {len(ids)} ({', '.join(ids)})")
        obj = start_pose_from_trc(source, frame, person, axes=args.axes, markers=args.markers,
                                  first_frame=args.trc_first_frame)
    else:
        obj = start_pose_from_frame_objects(source, frame, ids)
    _write(scene, obj, out, sheet)
    print(f"imported the start pose of {', '.join(obj['people'])} at frame {frame} from {source}; wrote {out} and "
          f"{sheet}")
    return 0


def run(args: argparse.Namespace) -> int:
    from stratapose.scene.load import load_scene
    from stratapose.tracking.config import load_config

    if args.seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {args.seed}")
    if args.particles is not None and args.particles < 20:
        raise InputError(f"--particles must be at least 20, got {args.particles}")
    scene = load_scene(args.scene, truth=False)  # the truth is never opened
    out = Path(args.output) if args.output else scene.folder / "init.json"
    if out.exists() and not args.force:
        raise InputError(f"{out} exists: use --force to overwrite it")
    sheet = Path(args.sheet) if args.sheet else out.with_name(out.stem + "-sheet.png")
    if sheet.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"--sheet {sheet}: the sheet is written as .png or .jpg")
    if args.source is not None:
        return _imported(args, scene, out, sheet)
    cfg = load_config(args.config)
    from stratapose.plugin.registry import load_registry
    from stratapose.tracking.plugin_calls import PluginCalls

    registry = load_registry()
    calls = PluginCalls(registry)
    record = registry.initialiser(args.method)
    settings = {} if args.particles is None else {"particles": args.particles}
    if args.particles is not None and args.method != "hull-search":
        raise InputError(f"--particles belongs to the hull-search initialiser, not {args.method!r}")
    initialiser = calls.call("initialisers", args.method, "its factory", record.factory, settings)
    t0 = time.perf_counter()
    result = calls.call("initialisers", args.method, "find", initialiser.find, scene, cfg, frame=args.frame,
                        seed=args.seed, backend=args.backend, device=args.device, threads=args.threads)
    elapsed = time.perf_counter() - t0
    _write(scene, result.frame_object, out, sheet)
    frame = result.frame_object["frame"]
    print(f"found {len(result.matched)} people at frame {frame} in {elapsed:.1f} s "
          f"({len(result.blobs)} in the visual hull):")
    for pid, blob in result.matched.items():
        conf = ", ".join(f"{k} {v:.2f}" for k, v in result.confidence[pid].items())
        print(f"  {pid}: on the floor at {[round(float(x), 2) for x in blob.centre]}, hull {blob.height:.2f} m tall; "
              f"confidence {conf}")
    print(f"wrote {out} and {sheet}")
    return 0
