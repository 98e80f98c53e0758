"""``stratapose export``: a tracker run written as BVH, TRC, C3D, CSV or NPZ.

:func:`export_run` reads the run (:mod:`stratapose.export.tracks`), optionally smooths the
joint tracks (:mod:`stratapose.export.smooth`), turns and scales them into the export frame
(:mod:`stratapose.export.axes`) and writes the format's files into a new folder, with
``export.json`` describing what was written. The files are written into a temporary folder
beside the destination and moved into place once all are complete, so a failed export
leaves nothing half-written and never touches an existing folder unless ``force``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path


from stratapose import __version__
from stratapose.errors import InputError
from stratapose.export import axes, bvh, c3d, smooth, table, trc
from stratapose.export.tracks import load_take

__all__ = ["FORMATS", "DEFAULTS", "export_run"]

FORMATS = ("bvh", "trc", "c3d", "csv", "npz")
#: Per format, the default (up, units): each format's common use. None keeps the world frame.
DEFAULTS: dict[str, tuple[str | None, str]] = {"bvh": ("y", "cm"), "trc": ("y", "m"), "c3d": ("z", "mm"),
                                                "csv": (None, "m"), "npz": (None, "m")}


def _destination(dest: Path, force: bool) -> None:
    if dest.exists() and not dest.is_dir():
        raise InputError(f"-o {dest}: exists and is not a folder")
    if dest.is_dir() and any(dest.iterdir()) and not force:
        raise InputError(f"-o {dest}: the folder exists and is not empty; choose another with -o DIR, or --force "
                         f"to replace the files this export writes")


def _move_into(tmp: Path, dest: Path) -> list[Path]:
    names = sorted(p.name for p in tmp.iterdir())
    if not dest.exists():
        os.replace(tmp, dest)
    else:
        for name in names:
            os.replace(tmp / name, dest / name)
        shutil.rmtree(tmp, ignore_errors=True)
    return [dest / n for n in names]


def export_run(out: str | Path, fmt: str, dest: str | Path | None = None, *, person: str | None = None,
               frames: str | None = None, smooth_hz: float | None = None, up: str | None = None,
               units: str | None = None, scene: str | Path | None = None, force: bool = False) -> list[Path]:
    """Export the tracker run in ``out`` as ``fmt``.

    Parameters
    ----------
    out : the tracker output folder (``poses.jsonl``, ``run.json``).
    fmt : one of :data:`FORMATS`.
    dest : the folder to write (default ``out/<fmt>``); must not exist or be empty unless ``force``.
    person : only this person; frames : ``"A:B"`` inclusive scene frames.
    smooth_hz : zero-phase low-pass cut-off for the joint tracks (None: raw).
    up : ``"y"`` or ``"z"`` (default per :data:`DEFAULTS`); units : ``m``, ``cm`` or ``mm``.
    scene : the scene folder, for runs whose ``run.json`` lacks the body dimensions.
    force : replace the files of an earlier export in ``dest``.

    Returns
    -------
    The paths written, ``export.json`` last.

    Raises
    ------
    InputError
        Bad input, naming the file or flag (exit 2 on the command line).
    """
    if fmt not in FORMATS:
        raise InputError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    up = DEFAULTS[fmt][0] if up is None else up
    units = DEFAULTS[fmt][1] if units is None else units
    if up is not None and up not in axes.EXPORT_UPS:
        raise InputError(f"--up: expected y or z, got {up!r}")
    if units not in axes.UNITS:
        raise InputError(f"--units: expected m, cm or mm, got {units!r}")
    out = Path(out)
    take = load_take(out, scene=scene, person=person, frames=frames)
    if smooth_hz is not None:
        smooth_hz = smooth.check_cutoff(smooth_hz, take.fps)
    dest = out / fmt if dest is None else Path(dest)
    _destination(dest, force)
    W = axes.world_to_export(take.up, up)
    world = [t.joints if smooth_hz is None else smooth.smooth_tracks(t.joints, ~t.absent, take.fps, smooth_hz)
             for t in take.people]
    exported = [axes.to_export(j, W, units) for j in world]
    up_name = up if up is not None else f"world {take.up}"
    manifest = {
        "format": fmt, "stratapose": __version__, "source": str((out / "poses.jsonl").resolve()),
        "dimensions_from": take.dims_source, "frames": [int(take.frames[0]), int(take.frames[-1])],
        "fps": take.fps, "scene_up": take.up, "up": up_name, "units": units, "world_to_export": W.tolist(),
        "smooth_hz": smooth_hz, "smoothing": None if smooth_hz is None else
        "2nd-order Butterworth low-pass run forwards and backwards, each run of present frames on its own",
        "people": {t.id: {"body_model": t.body_model,
                          "absent_frames": [int(f) for f, a in zip(take.frames, t.absent) if a],
                          "lost_frames": [int(f) for f, m in zip(take.frames, t.lost.any(axis=1)) if m]}
                   for t in take.people},
    }
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the export folder is an ordinary one
    try:
        files: list[Path] = []
        for t, world_j, J in zip(take.people, world, exported):
            if fmt == "bvh":
                params = None if smooth_hz is None else smooth.smooth_tracks(t.params, ~t.absent, take.fps, smooth_hz)
                files += bvh.write_person(t, take.frames, world_j, take.fps, W, units, up, tmp,
                                          {"source": manifest["source"], "dimensions_from": take.dims_source,
                                           "smooth_hz": smooth_hz}, params)
            elif fmt == "trc":
                files += trc.write_person(t, take.frames, J, take.fps, units, tmp)
            elif fmt == "c3d":
                files += c3d.write_person(t, take.frames, J, take.fps, units, up, tmp)
        if fmt == "csv":
            files += table.write_csv(take.people, take.frames, exported, take.fps, tmp)
        elif fmt == "npz":
            files += table.write_npz(take.people, take.frames, exported, take.fps,
                                     {"units": units, "up": up_name, "smooth_hz": smooth_hz, "world_to_export": W},
                                     tmp)
        manifest["files"] = [p.name for p in files]
        (tmp / "export.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        written = _move_into(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    order = {name: k for k, name in enumerate(manifest["files"] + ["export.json"])}
    return sorted(written, key=lambda p: order.get(p.name, len(order)))
