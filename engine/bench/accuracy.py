"""`stratapose bench accuracy DIR`: tracking accuracy on synth renders of every BVH take in DIR.

Cases (:func:`plan_cases`), from the ``*.bvh`` files found under DIR (recursively), sorted
by file stem (then path):

- one person per take: ``synth --motion TAKE`` (the person centred);
- ``MIX2_COUNT`` two-person mixes: of the ``n`` sorted takes, mix ``i`` (0-based) is takes
  ``i`` and ``i + n // 2``; ``MIX3_COUNT`` three-person mixes: takes ``i``, ``i + n // 3``,
  ``i + 2 n // 3`` (``synth --people P --motion A.bvh,B.bvh[,C.bvh]``, the default ``ring``
  placement). Fewer takes than people in a mix: no such mix.

Every case is rendered with ``synth`` (5 cameras, 640x480, 25 fps, scene seed 0) over its
first ``frames`` frames (250; a take with fewer frames at 25 fps gives all it has; a mix,
its shortest take's). A take that leaves the capture volume (some frame where fewer than
``MIN_VIEWS`` of the cameras see every joint of every person: a long BVH walk, centred, goes
out past the cameras at both ends) is rendered again from the start of its longest run of
frames that enough cameras see, over that run (``synth --start-frame``, the window placed as
a take), up to ``WINDOW_TRIES`` times; the row's ``start_frame`` says where it begins in the
take. The case is then tracked with the default config (or ``--config``) for seeds 0 ..
``seeds - 1`` (3). ``--model-error L,R,J`` renders the same takes with a mismatched tracking
model (``synth --model-error``). ``--quick``: the takes named in ``QUICK_TAKES`` that DIR
holds (else its first two), the first two-person mix of those, ``QUICK_FRAMES`` frames, one
seed.

Takes whose stem is in ``HELD_OUT`` are held out of every tuning: they are run and reported
like the others but in their own section (``held_out`` in the JSON); a mix is held out when
any of its takes is.

Figures per run are ``stratapose evaluate``'s (:func:`~stratapose.evaluation.report.evaluate_run`):
``mean_mm`` (``overall_mm``: over the people, joints and frames with truth, the init frame
excluded), the worst joint (highest mean error of any person's joint), ``pck_50`` (mean over
the people), ``longest_lost_run`` (the longest of any person), and per person ``mean_mm``.
The table gives the median over seeds of each; the JSON also every seed's values.

Cache: scenes under ``WORK/scenes/<case>-<key>`` and runs under ``WORK/runs/<case>-<key>/
seed<S>``; ``key`` hashes what makes them (BVH file contents, frames, model error; for runs
also the config file's text, the particle count and the stratapose version). A scene or run
whose ``bench.json`` marker holds the same key is reused; ``force`` redoes them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from stratapose.errors import InputError

__all__ = ["HELD_OUT", "QUICK_TAKES", "QUICK_FRAMES", "FRAMES", "FPS", "CAMERAS", "MIX2_COUNT", "MIX3_COUNT",
           "MIN_VIEWS", "WINDOW_TRIES", "Case", "views_per_frame", "longest_run", "find_takes", "plan_cases",
           "run_accuracy_bench", "summarise"]

#: held out of every tuning (file stems): the Bandai kick, dance-short and bye, CMU 131_03
HELD_OUT = ("dataset-1_kick_normal_001", "dataset-1_dance-short_normal_001", "dataset-1_bye_normal_001", "131_03")
#: ``--quick``'s one-person takes (those DIR holds; else its first two)
QUICK_TAKES = ("dataset-1_punch_normal_001", "dataset-1_walk_normal_001")
QUICK_FRAMES = 60
FRAMES = 250
FPS = 25.0
CAMERAS = 5
MIX2_COUNT = 3
MIX3_COUNT = 2
#: a frame is inside the capture volume when at least this many cameras see every joint of every person
MIN_VIEWS = 4
#: renders of a shorter window at most, for a take that leaves the volume
WINDOW_TRIES = 3
_MARKER = "bench.json"


@dataclass(frozen=True)
class Case:
    """One benchmark case: its name, BVH files (one per person) and whether it is held out."""

    name: str
    takes: tuple[Path, ...]
    held_out: bool

    @property
    def people(self) -> int:
        return len(self.takes)


def find_takes(folder: str | Path) -> list[Path]:
    """Every ``*.bvh`` under ``folder`` (recursively), sorted by stem then path.

    Raises
    ------
    InputError
        ``folder`` is not a folder, or holds no BVH file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"bench accuracy: {folder}: not a folder (give a folder of BVH takes)")
    takes = sorted((p for p in folder.rglob("*") if p.suffix.lower() == ".bvh" and p.is_file()),
                   key=lambda p: (p.stem, str(p)))
    if not takes:
        raise InputError(f"bench accuracy: {folder}: no .bvh file in it or below it")
    return takes


def plan_cases(takes: Sequence[Path], quick: bool = False, singles_only: bool = False) -> list[Case]:
    """The cases for ``takes`` (sorted as :func:`find_takes`): see the module docstring;
    ``singles_only`` (``--singles``) leaves out the mixes."""
    takes = list(takes)
    if quick:
        chosen = [t for name in QUICK_TAKES for t in takes if t.stem == name][:len(QUICK_TAKES)] or takes[:2]
        singles, mixes = chosen, ([(chosen[0], chosen[1])] if len(chosen) >= 2 else [])
    else:
        n = len(takes)
        singles = takes
        mixes = [(takes[i], takes[i + n // 2]) for i in range(MIX2_COUNT) if n >= 2 and i + n // 2 < n
                 and i < n // 2]
        mixes += [(takes[i], takes[i + n // 3], takes[i + 2 * (n // 3)]) for i in range(MIX3_COUNT)
                  if n >= 3 and i < n // 3]
    if singles_only:
        mixes = []
    cases = [Case(t.stem, (t,), t.stem in HELD_OUT) for t in singles]
    cases += [Case("+".join(t.stem for t in m), tuple(m), any(t.stem in HELD_OUT for t in m)) for m in mixes]
    return cases


def _digest(*parts: Any) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(repr(part).encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()[:12]


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _available_frames(path: Path) -> int:
    from stratapose.synth.bvh import read_bvh

    bvh = read_bvh(path)
    return int(np.floor((bvh.num_frames - 1) * FPS / bvh.fps + 1e-9)) + 1


def _cached(folder: Path, key: str) -> bool:
    try:
        return json.loads((folder / _MARKER).read_text(encoding="utf-8")).get("key") == key
    except (OSError, ValueError, AttributeError):
        return False


def _mark(folder: Path, key: str, what: dict) -> None:
    tmp = folder / (_MARKER + ".tmp")
    tmp.write_text(json.dumps({"key": key, **what}, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, folder / _MARKER)


def _quiet_main(args: list[str]) -> int:
    """``stratapose`` in this process with its stdout sent to stderr (stdout stays the report's)."""
    from stratapose.cli import main

    with contextlib.redirect_stdout(sys.stderr):
        return main(args)


@dataclass
class _Run:
    seed: int
    out: Path
    result: dict = field(default_factory=dict)


def views_per_frame(scene: Path) -> np.ndarray:
    """(F,) int: per frame of ``scene``'s ``groundtruth.jsonl``, the fewest cameras (over the
    people the truth has in that frame) in whose image every joint of the person lies, in
    front of the camera. A frame with nobody in it counts every camera."""
    from stratapose.scene.frame_objects import read_frame_objects
    from stratapose.scene.load import load_scene

    loaded = load_scene(scene)
    rig = loaded.rig
    counts = []
    for obj in read_frame_objects(loaded.groundtruth_path):
        least = len(rig)
        for person in obj["people"].values():
            if not person.get("joints"):
                continue
            X = np.array(list(person["joints"].values()), dtype=np.float64)
            seen = sum(bool(np.all(cam.in_image(cam.project(X)) & (cam.depth(X) > 0))) for cam in rig)
            least = min(least, seen)
        counts.append(least)
    return np.array(counts, dtype=np.int64)


def longest_run(mask: np.ndarray) -> tuple[int, int]:
    """``(start, length)`` of the longest run of True in ``mask`` (the first such run; (0, 0) if none)."""
    best, start = (0, 0), None
    for i, m in enumerate(list(mask) + [False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            if i - start > best[1]:
                best = (start, i - start)
            start = None
    return best


def _render_window(case: Case, start: int, frames: int, model_error: str | None, work: Path, force: bool,
                   log: Callable[[str], None]) -> Path:
    parts: list[Any] = [[_file_digest(t) for t in case.takes], frames, FPS, CAMERAS, model_error]
    if start:
        parts.append(("start", start))
    key = _digest("scene", *parts)
    folder = work / "scenes" / f"{case.name}-{key}"
    if not force and _cached(folder, key):
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    log(f"synth {case.name} ({case.people} people, {frames} frames" + (f" from frame {start})" if start else ")"))
    args = ["synth", str(folder), "--people", str(case.people), "--motion", ",".join(str(t) for t in case.takes),
            "--num-frames", str(frames), "--cameras", str(CAMERAS), "--fps", str(FPS), "--no-progress"]
    if start:
        args += ["--start-frame", str(start)]
    if model_error is not None:
        args += ["--model-error", model_error]
    if _quiet_main(args) != 0:
        raise InputError(f"bench accuracy: synth of {case.name} failed (see the messages above)")
    _mark(folder, key, {"case": case.name, "takes": [str(t) for t in case.takes], "frames": frames,
                        "start_frame": start, "model_error": model_error})
    return folder


def _render(case: Case, frames: int, model_error: str | None, work: Path, force: bool,
            log: Callable[[str], None]) -> tuple[Path, int, int]:
    """The case's scene, its frame count and the take frame it starts at (module docstring)."""
    frames = min([frames] + [_available_frames(t) for t in case.takes])
    start = 0
    folder = _render_window(case, start, frames, model_error, work, force, log)
    for _ in range(WINDOW_TRIES):
        inside = views_per_frame(folder) >= MIN_VIEWS
        if inside.all():
            break
        s, n = longest_run(inside)
        if n < 2:  # nothing to track inside the volume: keep the whole take
            break
        start, frames = start + s, n
        folder = _render_window(case, start, frames, model_error, work, force, log)
    return folder, frames, start


def _track(case: Case, scene: Path, seed: int, config: Path | None, particles: int | None, work: Path,
           force: bool, log: Callable[[str], None]) -> Path:
    from stratapose import __version__

    config_text = config.read_text(encoding="utf-8") if config is not None else None
    key = _digest("run", scene.name, seed, config_text, particles, __version__)
    out = work / "runs" / scene.name / f"seed{seed}"
    if not force and _cached(out, key) and (out / "poses.jsonl").is_file():
        return out
    log(f"track {case.name} seed {seed}")
    args = ["track", str(scene), "-o", str(out), "--seed", str(seed), "--no-progress", "--force"]
    if config is not None:
        args += ["--config", str(config)]
    if particles is not None:
        args += ["--particles", str(particles)]
    out.mkdir(parents=True, exist_ok=True)
    (out / _MARKER).unlink(missing_ok=True)
    if _quiet_main(args) != 0:
        raise InputError(f"bench accuracy: tracking {case.name} (seed {seed}) failed (see the messages above)")
    _mark(out, key, {"case": case.name, "seed": seed, "config": None if config is None else str(config),
                     "particles": particles})
    return out


def run_figures(out: Path, scene: Path) -> dict[str, Any]:
    """One run's figures from ``stratapose evaluate``'s JSON (see the module docstring)."""
    from stratapose.evaluation.report import evaluate_run

    ev = evaluate_run(out, scene).to_json()
    people = ev["people"]
    worst = max(((pid, j, mm) for pid, p in people.items() for j, mm in p["joints"].items() if mm is not None),
                key=lambda x: x[2])
    pcks = [p["pck_50"] for p in people.values() if p["pck_50"] is not None]
    return {
        "mean_mm": ev["overall_mm"],
        "worst_joint": worst[1] if len(people) == 1 else f"{worst[0]}.{worst[1]}",
        "worst_joint_mm": worst[2],
        "pck_50": float(np.mean(pcks)) if pcks else None,
        "longest_lost_run": max(p["longest_lost_run"] for p in people.values()),
        "people_mm": {pid: p["mean_mm"] for pid, p in people.items()},
    }


def _median(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def summarise(case: Case, frames: int, runs: list[_Run], start_frame: int = 0) -> dict[str, Any]:
    """A case's row: the median over seeds of each figure, and every seed's (``seeds``)."""
    per = [r.result for r in runs]
    joints: dict[str, list[float]] = {}
    for r in per:
        joints.setdefault(r["worst_joint"], []).append(r["worst_joint_mm"])
    people = list(per[0]["people_mm"]) if per else []
    return {
        "case": case.name, "people": case.people, "takes": [str(t) for t in case.takes], "frames": frames,
        "start_frame": start_frame, "held_out": case.held_out,
        "mean_mm": _median([r["mean_mm"] for r in per]),
        "worst_joint": max(joints, key=lambda j: (len(joints[j]), float(np.median(joints[j])))) if joints else None,
        "worst_joint_mm": _median([r["worst_joint_mm"] for r in per]),
        "pck_50": _median([r["pck_50"] for r in per]),
        "longest_lost_run": _median([r["longest_lost_run"] for r in per]),
        "worst_person_mm": _median([max(v for v in r["people_mm"].values() if v is not None) for r in per]),
        "people_mm": {pid: _median([r["people_mm"][pid] for r in per]) for pid in people},
        "seeds": [{"seed": run.seed, "out": str(run.out), **run.result} for run in runs],
    }


def run_accuracy_bench(folder: str | Path, *, quick: bool = False, seeds: int | None = None,
                       frames: int | None = None, model_error: str | None = None, work: str | Path,
                       config: str | Path | None = None, particles: int | None = None, force: bool = False,
                       singles_only: bool = False, log: Callable[[str], None] = lambda m: None) -> dict[str, Any]:
    """Render, track and evaluate every case; returns the report object (``--json``).

    Parameters
    ----------
    folder : a folder of BVH takes (searched recursively).
    quick : the ``--quick`` subset (module docstring); ``seeds`` and ``frames`` then default
        to 1 and ``QUICK_FRAMES`` instead of 3 and ``FRAMES``.
    model_error : ``"L,R,J"`` as ``synth --model-error``, or None.
    work : the cache folder (scenes, runs).
    config : a tracker.toml (default: the default config); ``particles`` overrides its count.
    force : redo cached scenes and runs.
    singles_only : one-person cases only (``--singles``).

    Returns
    -------
    dict
        ``{"folder", "quick", "seeds", "frames", "model_error", "config", "cases": [row, ...]}``,
        each row as :func:`summarise`.
    """
    seeds = (1 if quick else 3) if seeds is None else int(seeds)
    frames = (QUICK_FRAMES if quick else FRAMES) if frames is None else int(frames)
    if seeds < 1:
        raise InputError(f"--seeds must be at least 1, got {seeds}")
    if frames < 2:
        raise InputError(f"--frames must be at least 2 (the init frame and one tracked), got {frames}")
    if particles is not None and particles < 1:
        raise InputError(f"--particles must be at least 1, got {particles}")
    config = None if config is None else Path(config)
    if config is not None and not config.is_file():
        raise InputError(f"--config {config}: file not found")
    if model_error is not None:
        from stratapose.commands.synth import parse_model_error

        parse_model_error(model_error)
    work = Path(work)
    cases = plan_cases(find_takes(folder), quick, singles_only)
    rows = []
    for case in cases:
        scene, n, start = _render(case, frames, model_error, work, force, log)
        runs = []
        for seed in range(seeds):
            out = _track(case, scene, seed, config, particles, work, force, log)
            runs.append(_Run(seed, out, run_figures(out, scene)))
        rows.append(summarise(case, n, runs, start))
        log(f"{case.name}: {rows[-1]['mean_mm']:.1f} mm (median of {seeds} seed(s))")
    return {"folder": str(folder), "quick": quick, "singles_only": singles_only, "seeds": seeds, "frames": frames, "model_error": model_error,
            "config": None if config is None else str(config), "particles": particles, "cases": rows}
