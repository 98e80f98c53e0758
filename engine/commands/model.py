"""`stratapose model SCENE --person ID [--frame K] [-o FILE | --force]`: fit a person's
lengths, widths and radii to the silhouettes of every view (:mod:`stratapose.tracking.model_fit`)
and build their colour model.

Where it writes (docs/model.md):

- default: ``people/<id>.fitted.toml`` and its colour model ``people/<id>.fitted.colour.npz``
  beside it; the scene is unchanged (``scene.toml`` still names the old person file, and the
  tracker reads only ``people/<id>.colour.npz``);
- ``-o FILE``: the person file at FILE, the colour model at ``FILE`` without ``.toml`` plus
  ``.colour.npz``;
- ``--force``: over the scene's person file (the old one kept as ``<name>.toml.bak``) and the
  colour model as ``people/<id>.colour.npz`` (an old one kept as ``.colour.npz.bak``): the
  next ``stratapose track`` uses both.

An existing output is overwritten only with ``--force`` (kept as ``.bak``).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from stratapose.errors import InputError


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "model", help="fit a person's lengths, widths and radii to the silhouettes; writes the person file and "
                      "the colour model",
        description="Fit the body model of one person of the scene (lengths, shoulder and hip widths, limb and "
                    "torso radii) to the silhouettes of every view, starting from their person file (a height is "
                    "enough) and init.json's pose: the pose refined with the tracker's sampler and the dimensions "
                    "searched in turn, on frames K, K+10 and K+20. Prints the silhouette IoU per view before and "
                    "after, writes the fitted person file and the colour model. Never reads groundtruth.jsonl.")
    p.add_argument("scene", metavar="SCENE", help="scene folder (with init.json: run `stratapose init` first)")
    p.add_argument("--person", default=None, metavar="ID", help="the person to fit (default: the only one)")
    p.add_argument("--frame", type=int, default=None, metavar="K", help="first fit frame (default: the init frame)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("-o", "--output", default=None, metavar="FILE",
                   help="the fitted person file (default SCENE/people/<id>.fitted.toml; the colour model beside "
                        "it as <name>.colour.npz)")
    g.add_argument("--force", action="store_true",
                   help="write over the scene's person file (old one kept as <name>.toml.bak) and write the colour "
                        "model as people/<id>.colour.npz, which the tracker then uses")
    p.add_argument("--config", default=None, metavar="FILE", help="tracker.toml (its body model and cues are used)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--particles", type=int, default=None, metavar="N",
                   help="pose refinement particles per person (default 300)")
    p.add_argument("--rounds", type=int, default=None, metavar="N", help="pose + dimension rounds (default 3)")
    p.add_argument("--steps", default=None, metavar="S,S,...",
                   help="factor steps of every round's dimension search (default 0.12,0.06,0.03 then 0.04,0.02 then "
                        "0.02,0.01)")
    p.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    p.add_argument("--device", default=None, metavar="NAME", help="OpenCL device (substring of its name)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="PoCL worker threads")
    return p


def _backup(path: Path) -> Path | None:
    """Copy ``path`` to ``<name>.bak`` when it exists; returns the backup."""
    if not path.exists():
        return None
    bak = path.with_name(path.name + ".bak")
    shutil.copy2(path, bak)
    return bak


def outputs(scene, pid: str, output: str | None, force: bool) -> tuple[Path, Path]:
    """(person file, colour model) written for ``pid``; refuses an existing one without --force."""
    sp = next(sp for sp in scene.people if sp.id == pid)
    people = Path(scene.folder) / "people"
    if force:
        return Path(sp.model_path), people / f"{pid}.colour.npz"
    out = Path(output) if output else people / f"{pid}.fitted.toml"
    if out.suffix.lower() != ".toml":
        raise InputError(f"-o {out}: a person file is written as .toml")
    if out.resolve() == Path(sp.model_path).resolve():
        raise InputError(f"-o {out}: that is the scene's person file; use --force to write over it")
    colour = out.with_name(out.stem + ".colour.npz")
    for path in (out, colour):
        if path.exists():
            raise InputError(f"{path} exists: remove it or give another -o FILE (or --force to write over the "
                             f"scene's person file)")
    return out, colour


def parse_steps(text: str) -> tuple[float, ...]:
    """``"0.1,0.05"`` -> (0.1, 0.05); each step in (0, 0.5)."""
    try:
        steps = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--steps must be numbers separated by commas, e.g. 0.1,0.05, got {text!r}") from None
    if not steps or not all(0.0 < x < 0.5 for x in steps):
        raise InputError(f"--steps: every step must be between 0 and 0.5 (a factor 1 +- step), got {text!r}")
    return steps


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from stratapose.scene.load import load_scene
    from stratapose.tracking.config import load_config
    from stratapose.tracking.model_fit import FitSettings, colour_model, fit_person

    if args.seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {args.seed}")
    if args.rounds is not None and not 1 <= args.rounds <= 10:
        raise InputError(f"--rounds must be 1 to 10, got {args.rounds}")
    if args.particles is not None and args.particles < 20:
        raise InputError(f"--particles must be at least 20, got {args.particles}")
    scene = load_scene(args.scene, truth=False)  # the truth is never opened
    if scene.init is None:
        raise InputError(f"{Path(scene.folder) / 'init.json'}: missing: model creation starts from the start pose; "
                         f"run `stratapose init {args.scene}` first")
    ids = [sp.id for sp in scene.people]
    pid = args.person if args.person is not None else (ids[0] if len(ids) == 1 else None)
    if pid is None or pid not in ids:
        raise InputError(f"--person {args.person}: give the person to fit, one of {', '.join(ids)}"
                         if args.person is not None else
                         f"--person: give the person to fit, one of {', '.join(ids)}")
    out, colour_out = outputs(scene, pid, args.output, args.force)
    cfg = load_config(args.config)
    settings = FitSettings()
    if args.rounds is not None:
        settings = dataclasses.replace(settings, rounds=args.rounds)
    if args.steps is not None:
        settings = dataclasses.replace(settings, steps=(parse_steps(args.steps),))
    if args.particles is not None:
        settings = dataclasses.replace(settings, particles=args.particles)
    backend = {"backend": args.backend, "device": args.device, "threads": args.threads}
    t0 = time.perf_counter()
    result = fit_person(scene, cfg, pid, frame=args.frame, seed=args.seed, settings=settings, **backend)
    model, parts = colour_model(scene, cfg, result, pid)
    elapsed = time.perf_counter() - t0
    print(f"fitted {pid} on frames {', '.join(map(str, result.frames))} in {elapsed:.0f} s")
    print("silhouette IoU per view (mean over the fit frames), before -> after (the visual hull's, about the "
          "best a body model can reach):")
    hull = result.iou_hull or [float("nan")] * len(result.iou_before)
    for cam, a, b, h in zip(scene.rig.names, result.iou_before, result.iou_after, hull):
        print(f"  {cam}: {a:.3f} -> {b:.3f} (hull {h:.3f})")
    n = len(result.iou_before)
    print(f"  mean: {sum(result.iou_before) / n:.3f} -> {sum(result.iou_after) / n:.3f} (hull {sum(hull) / n:.3f})")
    print("factors of the starting dimensions: " + ", ".join(f"{k} {v:.3f}" for k, v in result.factors.items()))
    backups = [b for b in ((_backup(out), _backup(colour_out)) if args.force else ()) if b is not None]
    out.parent.mkdir(parents=True, exist_ok=True)
    result.person.save(out)
    model.save(colour_out, parts)
    print(f"wrote {out} and {colour_out}" + (f" (kept {', '.join(map(str, backups))})" if backups else ""))
    if not args.force:
        print(f"to track with it: point scene.toml's model of {pid} at {out.name} and rename the colour model "
              f"to people/{pid}.colour.npz, or run again with --force")
    return 0
