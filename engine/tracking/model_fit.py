"""Model creation (``stratapose model``): a person's lengths, widths and radii fitted to the
silhouettes of every view, from a person file (a height is enough) and a start pose.

Method (docs/model.md):

1. Poses. The start pose is ``init.json``'s; the tracker (default config, the starting body
   model) runs from the init frame to the last fit frame (``K``, ``K + 10``, ``K + 20`` where
   they exist) and gives the poses there.
2. Rounds (3), each: (a) every fit frame's pose is refined with the tracker's sampler on
   that frame alone, noise annealed as the start-pose search does
   (:mod:`stratapose.tracking.init_search`); a refined pose is kept only when it raises the
   person's silhouette IoU. (b) Coordinate descent over multiplicative factors of the
   starting person's dimensions (:data:`FACTORS`), each tried at ``1 +- step`` with shrinking
   steps, a change kept when it raises the mean IoU over views and frames. While the
   dimensions change, a pose is held as the pelvis position, the torso's rotation and every
   bone's direction; the joints are rebuilt with the new lengths (:func:`rebuild_joints`).
3. The score is the mean over fit frames and views of the IoU between the model's projected
   silhouette (:mod:`stratapose.body.silhouette`) and the image silhouette, leaving out the
   pixels of the other people's models.

The truth (``groundtruth.jsonl``) is never read. Randomness: the tracker runs' seeds only.
The torso's cross-sections are not carved (the body model's torso is one elliptic cylinder
with two caps; its two radii are fitted).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stratapose.body import silhouette as sil
from stratapose.body.layout import JOINT_INDEX, JOINTS
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.tracking.hull import floor_frame

log = logging.getLogger(__name__)

__all__ = ["FACTORS", "FitSettings", "FitResult", "apply_factors", "rebuild_joints", "fit_person"]

#: The dimension factors searched, and the keys each multiplies (``scale``: every length
#: and radius).
FACTORS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "scale": (("upper_arm", "forearm", "thigh", "shin", "shoulder_width", "hip_width", "torso", "neck_head"),
              ("upper_arm", "forearm", "thigh", "shin", "hand", "foot", "head", "torso")),
    "arm": (("upper_arm", "forearm"), ()),
    "forearm": (("forearm",), ()),
    "leg": (("thigh", "shin"), ()),
    "torso": (("torso",), ()),
    "neck_head": (("neck_head",), ()),
    "shoulder_width": (("shoulder_width",), ()),
    "hip_width": (("hip_width",), ()),
    "limb_radii": ((), ("upper_arm", "forearm", "thigh", "shin")),
    "torso_radii": ((), ("torso",)),
}
#: Pairs of factors also moved together, the second against the first so that their summed
#: lengths stay; with the legs first the held poses rise by the legs' change (legs longer,
#: torso shorter: the hips move up, the head and the feet stay). One factor at a time cannot
#: make that move without leaving the silhouette on the way.
TRADES: tuple[tuple[str, str], ...] = (("leg", "torso"), ("leg", "neck_head"), ("torso", "neck_head"))
#: Metres the held poses move along the up axis per unit of a step (the ``lift`` direction:
#: a start pose tracked with wrong lengths stands too high or too low).
LIFT_STEP = 0.25
#: Ranges of factors wider than :attr:`FitSettings.bounds`: limb radii (clothes: a long dress
#: makes the legs' silhouette twice as wide as the legs). Separate arm and leg radii factors
#: were tried: on a CMU take the search then took another path and tracked worse (41.9
#: against 36.9 mm, median of 3 seeds).
WIDE_BOUNDS: dict[str, tuple[float, float]] = {"limb_radii": (0.6, 2.5)}
LIMB_CHAINS = (("l_shoulder", "l_elbow", "l_wrist"), ("r_shoulder", "r_elbow", "r_wrist"),
               ("l_hip", "l_knee", "l_ankle"), ("r_hip", "r_knee", "r_ankle"))
TORSO_JOINTS = ("pelvis", "thorax", "head", "l_shoulder", "r_shoulder", "l_hip", "r_hip")


@dataclass(frozen=True)
class FitSettings:
    """Settings of the fit (defaults measured on synthetic BVH takes).

    Attributes
    ----------
    frame_offsets : fit frames after ``K`` (those in the scene are used).
    rounds : pose refinement + dimension search rounds.
    steps : per round, the factor steps of the coordinate descent.
    bounds : each factor's range.
    particles, refine_iterations, refine_start, refine_end : the pose refinement's particles
        per person, annealing steps and noise scales.
    spacing : metres between the rendered surface points (None: from the cameras' pixel size).
    """

    frame_offsets: tuple[int, ...] = (0, 10, 20)
    rounds: int = 3
    steps: tuple[tuple[float, ...], ...] = ((0.12, 0.06, 0.03), (0.04, 0.02), (0.02, 0.01))
    bounds: tuple[float, float] = (0.7, 1.4)
    particles: int = 300
    refine_iterations: int = 12
    refine_start: float = 2.0
    refine_end: float = 0.5
    spacing: float | None = None


@dataclass
class FitResult:
    """The fitted person, the factors found, the IoU per view before and after (mean over the
    fit frames), the fit frames and the fitted poses (frame -> person id -> (15, 3)), and the
    IoU per view of the person's visual hull (:func:`hull_iou`: about the best any body model
    can reach there)."""

    person: Person
    factors: dict[str, float]
    iou_before: list[float]
    iou_after: list[float]
    frames: list[int]
    joints: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    iou_hull: list[float] | None = None


def apply_factors(base: Person, factors: dict[str, float]) -> Person:
    """``base`` with its dimensions multiplied by ``factors`` (:data:`FACTORS`); the height
    follows the vertical lengths (legs, torso, neck and head)."""
    lengths = dict(base.lengths)
    radii = {k: tuple(v) for k, v in base.radii.items()}
    for name, value in factors.items():
        if name not in FACTORS:  # the search's ``lift`` moves poses, not dimensions
            continue
        lkeys, rkeys = FACTORS[name]
        for k in lkeys:
            lengths[k] *= value
        for k in rkeys:
            radii[k] = tuple(x * value for x in radii[k])
    vertical = ("thigh", "shin", "torso", "neck_head")
    height = base.height + sum(lengths[k] - base.lengths[k] for k in vertical)
    return Person(id=base.id, height=max(height, 0.3), lengths=lengths, radii=radii)


def torso_rotation(joints: np.ndarray) -> np.ndarray:
    """The torso frame (3, 3; columns +x left, +y up the spine, +z forward) of 15 joints."""
    j = {n: joints[JOINT_INDEX[n]] for n in TORSO_JOINTS}
    up = j["thorax"] - j["pelvis"]
    up = up / max(np.linalg.norm(up), 1e-12)
    left = (j["l_shoulder"] - j["r_shoulder"]) + (j["l_hip"] - j["r_hip"])
    left = left - (left @ up) * up
    left = left / max(np.linalg.norm(left), 1e-12)
    return np.stack([left, up, np.cross(left, up)], axis=-1)


def rebuild_joints(joints: np.ndarray, person: Person, up: np.ndarray | None = None,
                   lift: float = 0.0) -> np.ndarray:
    """The same pose with ``person``'s dimensions: the pelvis and the torso's rotation kept,
    the torso joints from ``person``, every limb bone along its old direction; with ``up``
    (the world's unit up vector) the whole pose then moved ``lift`` metres along it."""
    joints = np.asarray(joints, float)[:15]
    out = joints.copy()
    R = torso_rotation(joints)
    local = person.torso_joints()
    pelvis = joints[JOINT_INDEX["pelvis"]]
    for name in TORSO_JOINTS:
        out[JOINT_INDEX[name]] = pelvis + R @ (local[name] - local["pelvis"])
    keys = (("upper_arm", "forearm"),) * 2 + (("thigh", "shin"),) * 2
    for (a, b, c), (k1, k2) in zip(LIMB_CHAINS, keys):
        ia, ib, ic = JOINT_INDEX[a], JOINT_INDEX[b], JOINT_INDEX[c]
        d1 = joints[ib] - joints[ia]
        d2 = joints[ic] - joints[ib]
        out[ib] = out[ia] + person.lengths[k1] * d1 / max(np.linalg.norm(d1), 1e-12)
        out[ic] = out[ib] + person.lengths[k2] * d2 / max(np.linalg.norm(d2), 1e-12)
    if up is not None and lift:
        out += float(lift) * np.asarray(up, float)
    return out


class SilhouetteScore:
    """The mean silhouette IoU of one person's model over the fit frames and views.

    Parameters
    ----------
    rig : the cameras.
    silhouettes : frame -> per camera (h, w) 0/1 masks.
    ignore : frame -> per camera masks of the other people's models (or None).
    make_body : Person -> body model (``shapes``, ``params_from_joints``, ``segment_frames``).
    spacing : metres between surface points.
    """

    def __init__(self, rig, silhouettes: dict[int, list[np.ndarray]], ignore: dict[int, list | None],
                 make_body, spacing: float) -> None:
        self.cams = list(rig)
        self.silhouettes = silhouettes
        self.ignore = ignore
        self.make_body = make_body
        self.spacing = spacing
        self.evaluations = 0

    def per_view(self, person: Person, joints: dict[int, np.ndarray]) -> np.ndarray:
        """(frames, views) IoU of ``person`` at ``joints`` (frame -> (15, 3))."""
        self.evaluations += 1
        body = self.make_body(person)
        pts = sil.segment_points(body.shapes(), self.spacing)
        out = []
        for f, j in joints.items():
            R, t = body.segment_frames(np.asarray(body.params_from_joints(j), float)[None])
            X = sil.posed_points(pts, R[0], t[0])
            ign = self.ignore.get(f) or [None] * len(self.cams)
            out.append([sil.iou(sil.render_mask(cam, X, self.spacing), s, g)
                        for cam, s, g in zip(self.cams, self.silhouettes[f], ign)])
        return np.asarray(out, float)

    def __call__(self, person: Person, joints: dict[int, np.ndarray]) -> float:
        return float(self.per_view(person, joints).mean())


def _lengths_of(base: Person, name: str) -> float:
    return sum(base.lengths[k] for k in FACTORS[name][0])


def _directions(base: Person):
    """The search's directions: every factor alone, then every :data:`TRADES` pair. Each is a
    function (factors, signed step, bounds) -> the moved factors, or None when a bound stops
    it (a pair moves its second factor against the first, keeping their summed lengths)."""
    def single(name):
        def move(f, step, bounds):
            g = dict(f)
            g[name] = float(np.clip(f[name] * (1.0 + step), *WIDE_BOUNDS.get(name, bounds)))
            return g if g[name] != f[name] else None
        return move

    def trade(a, b):
        la, lb = _lengths_of(base, a), _lengths_of(base, b)

        def move(f, step, bounds):
            g = dict(f)
            g[a] = float(np.clip(f[a] * (1.0 + step), *bounds))
            g[b] = float(np.clip(f[b] - (g[a] - f[a]) * la / lb, *bounds))
            kept = abs((g[a] - f[a]) * la + (g[b] - f[b]) * lb) < 1e-9
            if a == "leg":  # the pelvis rises with the legs: the feet and the head stay
                g["lift"] = f.get("lift", 0.0) + (g[a] - f[a]) * la * f["scale"]
            return g if g[a] != f[a] and kept else None
        return move

    def lift(f, step, bounds):
        g = dict(f)
        g["lift"] = f.get("lift", 0.0) + LIFT_STEP * step
        return g

    return [single(n) for n in FACTORS] + [trade(a, b) for a, b in TRADES] + [lift]


def search_dimensions(score: SilhouetteScore, base: Person, factors: dict[str, float],
                      joints: dict[int, np.ndarray], steps: tuple[float, ...],
                      bounds: tuple[float, float], up: np.ndarray | None = None) -> tuple[dict[str, float], float]:
    """Coordinate descent over ``factors`` (and the :data:`TRADES` pairs) at each of ``steps``;
    poses held by :func:`rebuild_joints` (with ``up``: feet kept on the floor). Returns the
    factors and their score."""
    def value(f: dict[str, float]) -> float:
        p = apply_factors(base, f)
        return score(p, {k: rebuild_joints(j, p, up, f.get("lift", 0.0)) for k, j in joints.items()})

    best = value(factors)
    f = dict(factors)
    directions = _directions(base)
    for step in steps:
        for _ in range(2):  # passes at this step while something improves
            improved = False
            for move in directions:
                for sign in (1.0, -1.0):
                    g = move(f, sign * step, bounds)
                    if g is None:
                        continue
                    s = value(g)
                    if s > best + 1e-5:
                        f, best, improved = g, s, True
                        break
            if not improved:
                break
        log.info("model: step %.3f: IoU %.4f, %s", step, best, {k: round(v, 3) for k, v in f.items()})
    return f, best


def _frame_object(frame: int, joints: dict[str, np.ndarray]) -> dict:
    return {"frame": int(frame), "people": {pid: {"joints": {n: [float(x) for x in j[k]] for k, n in
                                                             enumerate(JOINTS)}} for pid, j in joints.items()}}


def _with_person(scene, pid: str, person: Person):
    people = tuple(dataclasses.replace(sp, person=person) if sp.id == pid else sp for sp in scene.people)
    return dataclasses.replace(scene, people=people)


def track_poses(scene, cfg: dict[str, Any], last: int, seed: int, **backend: Any) -> dict[int, dict[str, np.ndarray]]:
    """Every person's joints (15, 3) at every frame from the init frame to ``last`` (the
    tracker from ``init.json``)."""
    from stratapose.api import Tracker

    f0 = scene.init_frame
    out = {f0: {sp.id: j for sp, j in zip(scene.people, scene.init_joints())}}
    if last > f0:
        with Tracker(scene, cfg, seed=seed, **backend) as tracker:
            for res in tracker.track(range(f0 + 1, last + 1)):
                if res.absent:  # lost and not found in the hull (re-acquisition): no pose to fit
                    raise InputError(f"model: the tracker lost {', '.join(res.absent)} at frame {res.frame} (reported "
                                     f"absent) on the way from init.json's frame {f0} to the fit frames; choose "
                                     f"another --frame, or check init.json and the silhouettes")
                out[res.frame] = {pid: p.joints[:15] for pid, p in res.people.items()}
    return out


def refine_pose(scene, cfg: dict[str, Any], frame: int, joints: dict[str, np.ndarray], seed: int,
                s: FitSettings, **backend: Any) -> dict[str, np.ndarray]:
    """Every person's pose at ``frame`` refined by the tracker's sampler on that frame alone."""
    from stratapose.tracking.init_search import InitSettings, search_config, search_registry
    from stratapose.tracking.tracker import Tracker

    sc = dataclasses.replace(scene, init=_frame_object(frame, joints))
    tracker = Tracker(sc, search_config(cfg, InitSettings(particles=s.particles)), seed=seed,
                      registry=search_registry(), **backend)
    with tracker:
        tracker.setup()
        _, images, sils, packed, _ = tracker._load(frame)
        est = None
        for scale in np.geomspace(s.refine_start, s.refine_end, s.refine_iterations):
            tracker.noise_scale = float(scale)
            est = tracker.track_frame(frame, images, sils, packed)
    return {pid: np.asarray(e["joints"], float)[:15] for pid, e in est.items()}


def _silhouettes(scene, frames: list[int]) -> dict[int, list[np.ndarray]]:
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    out = {}
    with FrameReader(scene) as reader:
        keyer = Silhouettes(scene, reader)
        keyer.masks(scene.init_frame, reader.read(scene.init_frame))  # the keyer's thresholds, as tracking does
        for f in frames:
            out[f] = keyer.masks(f, reader.read(f))
    return out


def _ignore_masks(scene, pid: str, make_body, poses: dict[int, dict[str, np.ndarray]], spacing: float):
    """Per frame, per camera: the other people's rendered models, dilated by 2 pixels."""
    import cv2

    out: dict[int, list | None] = {}
    others = [sp for sp in scene.people if sp.id != pid]
    for f, joints in poses.items():
        if not others:
            out[f] = None
            continue
        Xs = []
        for sp in others:
            body = make_body(sp.person)
            R, t = body.segment_frames(np.asarray(body.params_from_joints(joints[sp.id]), float)[None])
            Xs.append(sil.posed_points(sil.segment_points(body.shapes(), spacing), R[0], t[0]))
        X = np.concatenate(Xs)
        out[f] = [cv2.dilate(sil.render_mask(cam, X, spacing), np.ones((5, 5), np.uint8)) for cam in scene.rig]
    return out


def hull_iou(rig, up: str, silhouettes: dict[int, list[np.ndarray]], ignore: dict[int, list | None],
             centres: dict[int, np.ndarray], *, cell: float = 0.02, radius: float = 1.0) -> list[float]:
    """Per view, the mean over frames of the IoU between the silhouette and the projection of
    the person's part of the visual hull: the kept cells (:func:`stratapose.tracking.hull.carve`
    at ``cell`` metres) within ``radius`` metres of the floor point under ``centres[frame]``
    (the person's pelvis), the other people's pixels (``ignore``) left out as the fit does."""
    from stratapose.tracking.hull import carve

    out = []
    for f, sils in silhouettes.items():
        h = carve(rig, [(np.asarray(m) != 0).astype(np.uint8) for m in sils], up, cell=cell)
        mine = h.near(h.floor.to_floor(np.asarray(centres[f], float))[:2], radius)
        ign = ignore.get(f) or [None] * len(rig)
        out.append([sil.iou(mine.silhouette(cam), m, g) for cam, m, g in zip(rig, sils, ign)])
    return [float(x) for x in np.mean(np.asarray(out, float), axis=0)]


def fit_person(scene, cfg: dict[str, Any], pid: str, *, frame: int | None = None, seed: int = 0,
               settings: FitSettings | None = None, **backend: Any) -> FitResult:
    """Fit person ``pid``'s dimensions to the silhouettes (see the module's method).

    Parameters
    ----------
    scene : a loaded scene with ``init.json``.
    cfg : the effective tracker config (body model and cues).
    pid : the person fitted; the others keep their person files.
    frame : ``K``, the first fit frame (default the init frame; not before it).
    seed : the tracker runs' seed.
    backend : ``backend``, ``device``, ``threads`` of the tracker.
    """
    from stratapose.plugin.registry import load_registry
    from stratapose.tracking.models import make_bodies
    from stratapose.tracking.plugin_calls import PluginCalls

    s = settings or FitSettings()
    if scene.init is None:
        raise InputError(f"{scene.folder / 'init.json'}: missing: model creation starts from the init pose; run "
                         f"`stratapose init {scene.folder}` first")
    ids = [sp.id for sp in scene.people]
    if pid not in ids:
        raise InputError(f"--person {pid}: not a person of the scene (people: {', '.join(ids)})")
    f0 = scene.init_frame
    K = f0 if frame is None else int(frame)
    if K not in scene.frames or K < f0:
        raise InputError(f"--frame {K}: not a frame of the scene at or after the init frame {f0} "
                         f"(frames {scene.frames[0]}..{scene.frames[-1]})")
    frames = [K + d for d in s.frame_offsets if K + d in scene.frames]
    registry = load_registry(strict=bool(cfg["tracker"]["strict_plugins"]))
    name = cfg["tracker"]["body_model"]

    def make_body(person: Person):
        return make_bodies(PluginCalls(registry), registry, cfg, name, [person])[0]

    base = next(sp.person for sp in scene.people if sp.id == pid)
    rng = np.random.default_rng(seed)
    seeds = iter(rng.integers(0, 2 ** 31 - 1, size=4 + s.rounds * len(frames) * 2).tolist())
    tracked = track_poses(scene, cfg, frames[-1], next(seeds), **backend)
    poses = {f: {k: np.asarray(v, float) for k, v in tracked[f].items()} for f in frames}
    spacing = s.spacing
    if spacing is None:
        body = make_body(base)
        R, t = body.segment_frames(np.asarray(body.params_from_joints(poses[K][pid]), float)[None])
        X = sil.posed_points(sil.segment_points(body.shapes(), 0.02), R[0], t[0])
        pix = min(sil.pixel_size(cam, X) for cam in scene.rig)
        spacing = float(np.clip(0.5 * pix, 0.003, 0.015))
    silhouettes = _silhouettes(scene, frames)
    ignore = _ignore_masks(scene, pid, make_body, poses, spacing)
    score = SilhouetteScore(scene.rig, silhouettes, ignore, make_body, spacing)
    factors = {k: 1.0 for k in FACTORS}
    up = floor_frame(scene.up).up
    person = base
    before = None
    for r in range(s.rounds):
        current = _with_person(scene, pid, person)
        for f in frames:
            refined = refine_pose(current, cfg, f, poses[f], next(seeds), s, **backend)
            old = score(person, {f: poses[f][pid]})
            new = score(person, {f: refined[pid]})
            if new > old:
                poses[f] = refined
            log.info("model: round %d frame %d: pose IoU %.4f -> %.4f%s", r, f, old, new,
                     "" if new > old else " (kept the old pose)")
        if before is None:
            before = score.per_view(person, {f: poses[f][pid] for f in frames}).mean(axis=0)
        # a pose is held by its pelvis, torso rotation and bone directions (rebuild_joints)
        held = {f: poses[f][pid] for f in frames}
        factors, best = search_dimensions(score, base, factors, held, s.steps[min(r, len(s.steps) - 1)], s.bounds,
                                          up=up)
        person = apply_factors(base, factors)
        for f in frames:
            poses[f] = dict(poses[f])
            poses[f][pid] = rebuild_joints(held[f], person, up, factors.get("lift", 0.0))
        factors["lift"] = 0.0  # the poses now include it
        log.info("model: round %d: IoU %.4f (%d evaluations so far)", r, best, score.evaluations)
    after = score.per_view(person, {f: poses[f][pid] for f in frames}).mean(axis=0)
    pelvis = JOINT_INDEX["pelvis"]
    reference = hull_iou(scene.rig, scene.up, silhouettes, ignore, {f: poses[f][pid][pelvis] for f in frames})
    factors = {k: v for k, v in factors.items() if k in FACTORS}
    return FitResult(person=person, factors=factors, iou_before=[float(x) for x in before],
                     iou_after=[float(x) for x in after], frames=frames, joints=poses, iou_hull=reference)


def colour_model(scene, cfg: dict[str, Any], result: FitResult, pid: str):
    """The fitted person's colour model at the init frame and init.json's pose, exactly as the
    tracker builds one when there is no file (the fitted body model's parameters of those
    joints; a z-buffer of every person's model). Returns (ColourModel, part names).

    Built at the refined poses of the fit frames instead (or at init.json's pose rebuilt with
    the fitted lengths), it tracked worse on a synthetic take (CMU 131_01, median of 3 seeds:
    42.2 and 43.1 against 36.9 mm)."""
    from stratapose.backends.colour_model import build_colour_models
    from stratapose.plugin.registry import load_registry
    from stratapose.scene.reader import FrameReader
    from stratapose.tracking.models import make_bodies
    from stratapose.tracking.plugin_calls import PluginCalls

    registry = load_registry(strict=bool(cfg["tracker"]["strict_plugins"]))
    persons = [result.person if sp.id == pid else sp.person for sp in scene.people]
    bodies = make_bodies(PluginCalls(registry), registry, cfg, cfg["tracker"]["body_model"], persons)
    from stratapose.scene.frame_objects import joints_array

    f = scene.init_frame
    poses = []
    for sp, body in zip(scene.people, bodies):
        j = joints_array(scene.init, sp.id)
        R, t = body.segment_frames(np.asarray(body.params_from_joints(j), float)[None])
        poses.append((R[0], t[0]))
    with FrameReader(scene) as reader:
        images = reader.read(f)
    k = [sp.id for sp in scene.people].index(pid)
    return build_colour_models(scene.rig, images, bodies, poses)[k], bodies[k].layout.parts
