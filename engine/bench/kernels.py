"""`stratapose bench kernels`: timings of the cue kernels on synth scenes.

Cases (conventions, bench section): ``light`` (one person walking, 3 cameras, 500 particles)
and ``heavy`` (two people bumping, 5 cameras, 1000 particles), 640x480, or one ``custom``
case. Each runs on a synth scene written to a temporary folder, keyed with the chroma keyer,
with a colour model built at the frame and particles drawn around the true poses with one
frame of the default dynamics noise (:func:`dynamics_sd`). Per cue,
and for the three cues together, it times repeated evaluations of both layers (torso; the four
limbs) for every person, including the particle upload, readback and the reduction to
per-part costs; the ``all:*`` records also include the per-frame work (HSV conversion, bit
packing, distance transforms for edge-dt, in a 2-thread pool; upload). The NumPy reference runs the same work
in the same run (``speedup_vs_numpy``), and a ``limit`` record measures the machine's random
gather throughput from the same packed silhouettes.

With ``--cue NAME`` (:func:`run_cue_bench`) any registered cue, built-in or third-party, is
timed instead, through the plugin protocol: its factory gets a ``CueContext`` on the bench's
backend (default settings), then each repeat calls ``prepare_frame`` once with the case's
``FrameData`` (packed once beforehand, not timed) and ``evaluate`` for both layers of every
person. Its ``cue:NAME`` records carry three more fields: ``prepare_ms`` and ``evaluate_ms``
(medians of the two parts), ``distribution`` (the cue's).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stratapose.backends.base import CueBackend
from stratapose.backends.costs import part_costs
from stratapose.backends.packing.frame import FrameInputs, pack_frame
from stratapose.backends.packing.inputs import SceneInputs
from stratapose.bench.fixtures import perturb_params

LAYERS = ((0,), (1, 2, 3, 4))
PACK_THREADS = 2  # the per-frame packing of the all:* records runs in a 2-thread pool
SINGLE_CUES = ("overlap", "edge", "edge-dt", "colour")
ALL_CUES = {"all:edge-dt": ("overlap", "edge-dt", "colour"), "all:edge": ("overlap", "edge", "colour")}


@dataclass(frozen=True)
class Case:
    """A benchmark case."""

    name: str
    people: int
    cameras: int
    particles: int
    size: tuple[int, int] = (640, 480)


LIGHT = Case("light", 1, 3, 500)
HEAVY = Case("heavy", 2, 5, 1000)


@dataclass
class Prepared:
    """A case ready to time: scene inputs, the frame's images and silhouettes, particles."""

    case: Case
    scene: SceneInputs
    images: list[np.ndarray]
    silhouettes: list[np.ndarray]
    transforms: np.ndarray  # (people, P, 13, 12) float32
    points_per_part: int
    params: np.ndarray | None = None  # (people, P, 22) float64, the particles of ``transforms``
    rig: Any = None  # CameraRig
    bodies: tuple = ()  # per person its body model (paper-22)
    person_ids: tuple[str, ...] = ()
    fps: float = 25.0
    colour_models: tuple = ()


def dynamics_sd() -> np.ndarray | None:
    """Standard deviations (22,) of one frame of the default dynamics (``paper`` plugin defaults:
    torso centre, torso rotation vector, then per limb hand/foot x y z and swivel); None when
    the plugin is not importable. The rotation noise is added to the rotation vector (the
    plugin applies it in torso axes: the same spread for small angles)."""
    try:
        from stratapose.body.layout import LIMB_PARTS
        from stratapose.plugins.dynamics import PaperDynamics
    except ImportError:  # pragma: no cover
        return None
    d = PaperDynamics()
    limbs = [[d.limb_sd[p]] * 3 + [d.swivel_sd] for p in LIMB_PARTS]
    return np.r_[[d.torso_translation_sd] * 3, [d.torso_rotation_sd] * 3, np.ravel(limbs)]


def prepare(case: Case, rng: np.random.Generator, seed: int = 0, log: Callable[[str], None] = print) -> Prepared:
    """Write a synth scene for ``case``, key it, build the colour model and the particles."""
    from stratapose.backends.packing.scene import build_scene_inputs
    from stratapose.backends.colour_model import build_colour_models
    from stratapose.scene.reader import FrameReader
    from stratapose.body.kinematics import inverse, packed_transforms, segment_transforms, segment_transforms_from_joints
    from stratapose.scene.load import load_scene
    from stratapose.scene.segmentation.settings import SegmentationSettings
    from stratapose.scene.segmentation.silhouettes import segment
    from stratapose.synth.names import default_motion
    from stratapose.synth.take import synthesise

    motion = default_motion(case.people)
    with tempfile.TemporaryDirectory(prefix="stratapose-bench-") as tmp:
        out = Path(tmp) / case.name
        synthesise(out, people=case.people, cameras=case.cameras, num_frames=1, motion=motion, seed=seed,
                   size=case.size)
        scene = load_scene(out)
        images = FrameReader(scene).read(scene.init_frame)
    sils = segment(images, scene.rig, SegmentationSettings(method="chroma"))
    persons = [p.person for p in scene.people]
    joints = scene.init_joints()
    poses = [segment_transforms_from_joints(joints[i], p) for i, p in enumerate(persons)]
    from stratapose.body.models.paper22 import Paper22

    bodies = [Paper22(p) for p in persons]
    models = build_colour_models(scene.rig, images, bodies, poses)
    inputs = build_scene_inputs(scene.rig, bodies, models)
    T, X = [], []
    for i, person in enumerate(persons):
        params = perturb_params(inverse(joints[i], person), case.particles, rng, sd=dynamics_sd())
        R, t = segment_transforms(params, person)
        T.append(packed_transforms(R, t))
        X.append(params)
    ppp = int(np.diff(inputs.grid.part_start).min())
    log(f"{case.name}: {case.people} people, {case.cameras} cameras, {case.particles} particles, "
        f"{case.size[0]}x{case.size[1]}, {ppp} points per part, {inputs.rings.n_rings} contour rings")
    return Prepared(case, inputs, list(images), list(sils), np.ascontiguousarray(np.stack(T)), ppp,
                    params=np.stack(X), rig=scene.rig, bodies=tuple(bodies),
                    person_ids=tuple(p.id for p in scene.people), fps=float(scene.fps), colour_models=tuple(models))


def pack(prep: Prepared, cues: Sequence[str]) -> FrameInputs:
    """The per-frame packing the given cues need."""
    return pack_frame(prep.scene.cameras, prep.silhouettes, prep.images if "colour" in cues else None,
                      distance="edge-dt" in cues, threads=PACK_THREADS)


def evaluate_all(backend: CueBackend, prep: Prepared, cues: Sequence[str]) -> dict[str, float]:
    """Both layers for every person; returns per cue the number of samples (for lookups)."""
    samples = {c: 0.0 for c in cues}
    for layer in LAYERS:
        res = backend.evaluate(list(cues), prep.transforms, layer)
        for cue, s in res.items():
            part_costs(s)
            samples[cue] += float(s.count.sum())
    return samples


def _time(fn: Callable[[], object], repeats: int) -> tuple[np.ndarray, object]:
    out = fn()  # warm: PoCL compiles per kernel and local size at the first launch
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return np.array(ts), out


def _record(prep: Prepared, cues: str, backend: str, ts: np.ndarray, lookups: float, contour: float) -> dict:
    c = prep.case
    med = float(np.median(ts))
    return {
        "case": c.name, "cues": cues, "backend": backend, "people": c.people, "cameras": c.cameras,
        "particles": c.particles, "width": c.size[0], "height": c.size[1],
        "points_per_part": prep.points_per_part, "contour_points": contour, "repeats": int(len(ts)),
        "median_ms": 1000 * med, "p25_ms": 1000 * float(np.percentile(ts, 25)),
        "p75_ms": 1000 * float(np.percentile(ts, 75)),
        "evals_per_s": c.people * c.particles * c.cameras / med,
        "lookups_per_s": lookups / med, "speedup_vs_numpy": None,
    }


def nominal_lookups(prep: Prepared, cue: str, samples: dict[str, float]) -> float:
    """Lookups an evaluation of both layers makes: overlap and colour one per (point, camera,
    particle) (an upper bound: skipped pairs are not looked up); edge-dt one per contour point;
    edge at least one per (contour point, camera)."""
    c = prep.case
    grid = float(prep.scene.grid.grid.shape[1]) * c.particles * c.cameras
    if cue in ("overlap", "colour"):
        return grid
    if cue == "edge-dt":
        return samples.get("edge-dt", 0.0)
    if cue == "edge":
        return samples.get("edge", 0.0) * c.cameras
    return 0.0


def bench_backend(backend: CueBackend, prep: Prepared, repeats: int) -> list[dict]:
    """Records for every single cue and both ``all:*`` combinations on one backend."""
    backend.set_scene(prep.scene)
    full = pack(prep, SINGLE_CUES)
    backend.set_frame(full)
    records = []
    norm = prep.case.people * prep.case.particles * prep.case.cameras * 5
    for cue in SINGLE_CUES:
        ts, samples = _time(lambda: evaluate_all(backend, prep, [cue]), repeats)
        contour = samples[cue] / norm if cue.startswith("edge") else 0.0
        records.append(_record(prep, cue, backend.name, ts, nominal_lookups(prep, cue, samples), contour))
    for name, cues in ALL_CUES.items():
        def frame_and_cues(cues=cues):
            backend.set_frame(pack(prep, cues))
            return evaluate_all(backend, prep, cues)

        ts, samples = _time(frame_and_cues, repeats)
        edge = [c for c in cues if c.startswith("edge")][0]
        lookups = sum(nominal_lookups(prep, c, samples) for c in cues)
        records.append(_record(prep, name, backend.name, ts, lookups, samples[edge] / norm))
    backend.set_frame(full)
    return records


def gather_limit(backend: CueBackend, prep: Prepared, lookups: int, repeats: int, rng: np.random.Generator) -> dict:
    """Random gathers from the case's packed silhouettes: ``lookups`` of them."""
    frame = pack(prep, ())
    cams = prep.scene.cameras
    if backend.name == "opencl":
        cl = backend.cl
        per_item = 200
        n_items = max(1, lookups // per_item)
        ls = backend.local_size
        bits = backend._buffer(frame.bits)
        cami = backend._buffer(cams.cam_i)
        out = cl.Buffer(backend.ctx, cl.mem_flags.WRITE_ONLY, 4 * n_items)
        glob = (max(ls, (n_items + ls - 1) // ls * ls),)
        kern = backend.kernels["gather"]

        def run():
            kern(backend.queue, glob, (ls,), bits, cami, out, n_items, per_item, cams.n_cameras)
            backend.queue.finish()

        n = n_items * per_item
    else:
        c = rng.integers(0, cams.n_cameras, lookups)
        w, h, woff, wpr = (cams.cam_i[c, k] for k in (0, 1, 3, 4))
        x = (rng.random(lookups) * w).astype(np.int64)
        y = (rng.random(lookups) * h).astype(np.int64)
        word = woff + y * wpr + (x >> 5)
        shift = (x & 31).astype(np.uint32)
        bits = frame.bits

        def run():
            return int(((bits[word] >> shift) & np.uint32(1)).sum())

        n = lookups
    ts, _ = _time(run, repeats)
    rec = _record(prep, "gather", backend.name, ts, float(n), 0.0)
    rec["case"] = "limit"
    return rec


def run_bench(cases: Sequence[Case], backend: CueBackend, reference: CueBackend | None, repeats: int,
              reference_repeats: int, rng: np.random.Generator, seed: int = 0,
              log: Callable[[str], None] = print) -> list[dict]:
    """All records: per case the backend's (and the reference's) cue records, then one
    ``limit`` record per backend sized like the heaviest case's overlap evaluation."""
    records: list[dict] = []
    heaviest = None
    for case in cases:
        prep = prepare(case, rng, seed, log)
        log(f"{case.name}: timing {backend.name} ({repeats} repeats)")
        mine = bench_backend(backend, prep, repeats)
        ref = None
        if reference is not None and reference is not backend:
            log(f"{case.name}: timing the NumPy reference ({reference_repeats} repeats)")
            ref = bench_backend(reference, prep, reference_repeats)
        records += with_speedups(mine, ref, reference is backend)
        if heaviest is None or case.people * case.particles * case.cameras >= (
                heaviest.case.people * heaviest.case.particles * heaviest.case.cameras):
            heaviest = prep
    lookups = int(nominal_lookups(heaviest, "overlap", {}))
    limits = []
    for b in [backend] + ([reference] if reference is not None and reference is not backend else []):
        log(f"limit: {lookups} random gathers on {b.name}")
        limits.append(gather_limit(b, heaviest, lookups, repeats if b is backend else reference_repeats, rng))
    if reference is not None:
        ref = limits[-1]
        for rec in limits:
            rec["speedup_vs_numpy"] = ref["median_ms"] / rec["median_ms"]
    return records + limits


def cue_context(prep: Prepared, backend: CueBackend, name: str):
    """The ``CueContext`` a cue's factory gets in the bench: the case's rig, bodies, colour
    models, the default config and ``backend``'s compute context (its OpenCL context and
    queue; none on the NumPy backend)."""
    from stratapose.backends.compute import Compute
    from stratapose.plugin.context import CueContext
    from stratapose.tracking.config import load_config

    compute = getattr(backend, "compute", None) or Compute("numpy", "cpu (numpy)")
    return CueContext(rig=prep.rig, bodies=tuple(prep.bodies), person_ids=tuple(prep.person_ids), fps=prep.fps,
                      cue_names=(name,), compute=compute, config=load_config(),
                      colour_models=tuple(prep.colour_models))


def bench_cue(record: Any, backend: CueBackend, prep: Prepared, repeats: int, distribution: str = "") -> dict:
    """The ``cue:<name>`` record of one registered cue on one backend.

    Parameters
    ----------
    record : CueRecord
        The cue's record (``registry.cue(name)``); its factory is called once, with ``{}``.
    backend : CueBackend
        The engine backend of the context (the scene is set on it first).
    prep : Prepared
        The case.
    repeats : int
        Timed repeats after one untimed warm-up (whose outputs are checked with
        ``check_cue_output``).
    distribution : str
        Reported in the record.

    Returns
    -------
    dict
        The fields of the other records (``median_ms`` etc. of prepare_frame plus both layers'
        evaluate; ``lookups_per_s`` from the samples the cue counted, ``contour_points`` 0)
        and ``prepare_ms``, ``evaluate_ms`` (medians), ``distribution``.
    """
    from stratapose.plugin.context import FrameData, ParticleBatch, check_cue_output

    cue = record.factory(cue_context(prep, backend, record.name), {})
    packer = getattr(cue, "pack", None)
    t_pack = time.perf_counter()
    packed = {record.name: packer(prep.images, prep.silhouettes)} if packer is not None else {}
    pack_ms = 1000 * (time.perf_counter() - t_pack)  # background work in a run, reported apart
    data = FrameData(0, prep.images, prep.silhouettes, packed=packed)
    layout = prep.bodies[0].layout
    C = prep.case.cameras

    def once() -> tuple[float, float, list]:
        batches = [ParticleBatch(k, parts, prep.params, prep.transforms, layout=layout)
                   for k, parts in enumerate(layout.layers)]  # fresh per repeat, as per frame
        t0 = time.perf_counter()
        cue.prepare_frame(data)
        t1 = time.perf_counter()
        outs = [cue.evaluate(b) for b in batches]
        t2 = time.perf_counter()
        return t1 - t0, t2 - t1, list(zip(batches, outs))

    _, _, first = once()  # warm: kernel builds, first launches
    samples = 0.0
    for batch, out in first:
        check_cue_output(record.name, out, batch, record.per_camera, C)
        samples += float(np.maximum(out[1], 0).sum())
    prep_ts, eval_ts = [], []
    for _ in range(repeats):
        a, b, _ = once()
        prep_ts.append(a)
        eval_ts.append(b)
    rec = _record(prep, f"cue:{record.name}", backend.name, np.add(prep_ts, eval_ts), samples, 0.0)
    rec.update(prepare_ms=1000 * float(np.median(prep_ts)), evaluate_ms=1000 * float(np.median(eval_ts)),
               pack_ms=pack_ms, distribution=distribution)
    return rec


def run_cue_bench(cases: Sequence[Case], names: Sequence[str], registry: Any, backend: CueBackend,
                  reference: CueBackend | None, repeats: int, reference_repeats: int, rng: np.random.Generator,
                  seed: int = 0, log: Callable[[str], None] = print) -> list[dict]:
    """Per case, a ``cue:<name>`` record of every named cue on ``backend`` (then on the NumPy
    ``reference``, whose context has no OpenCL: the cue's NumPy path), as :func:`run_bench`
    orders its records; no ``limit`` record.

    Parameters
    ----------
    names : sequence of str
        Registered cue names (``registry.cue(name)``; an unknown one is a ``PluginError``).
    registry : Registry
        From ``stratapose.plugin.registry.load_registry()``.
    """
    records = [registry.cue(n) for n in names]  # unknown names fail before any scene is made
    dists = {n: registry.kinds["cues"][n].distribution for n in names}
    out: list[dict] = []
    for case in cases:
        prep = prepare(case, rng, seed, log)
        log(f"{case.name}: timing {', '.join(names)} on {backend.name} ({repeats} repeats)")
        mine = [bench_cue(r, backend, prep, repeats, dists[r.name]) for r in records]
        ref = None
        if reference is not None and reference is not backend:
            log(f"{case.name}: timing {', '.join(names)} on the NumPy reference ({reference_repeats} repeats)")
            ref = [bench_cue(r, reference, prep, reference_repeats, dists[r.name]) for r in records]
        out += with_speedups(mine, ref, reference is backend)
    return out


def with_speedups(mine: list[dict], ref: list[dict] | None, mine_is_reference: bool) -> list[dict]:
    """``mine`` (then ``ref``, record for record) with ``speedup_vs_numpy`` set: the reference's
    median over each of ``mine``'s; 1 for the reference itself; left as it is without one."""
    if ref is not None:
        for a, b in zip(mine, ref):
            a["speedup_vs_numpy"] = b["median_ms"] / a["median_ms"]
            b["speedup_vs_numpy"] = 1.0
        return mine + ref
    if mine_is_reference:
        for a in mine:
            a["speedup_vs_numpy"] = 1.0
    return mine


def format_table(records: Sequence[dict]) -> str:
    """A plain-text table of the records."""
    head = f"{'case':6} {'cues':12} {'backend':7} {'median ms':>10} {'p25':>8} {'p75':>8} {'evals/s':>10} " \
           f"{'Mlookups/s':>10} {'vs numpy':>8}"
    lines = [head]
    for r in records:
        sp = "" if r["speedup_vs_numpy"] is None else f"{r['speedup_vs_numpy']:.1f}x"
        lines.append(f"{r['case']:6} {r['cues']:12} {r['backend']:7} {r['median_ms']:10.1f} {r['p25_ms']:8.1f} "
                     f"{r['p75_ms']:8.1f} {r['evals_per_s']:10.0f} {r['lookups_per_s'] / 1e6:10.1f} {sp:>8}")
    return "\n".join(lines)
