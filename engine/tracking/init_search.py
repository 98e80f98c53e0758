"""The automatic start pose (``stratapose init``): people found in the visual hull's floor
plan, each pose found by a global search with the engine's own cues on one frame.

1. The silhouettes of the frame are carved into a visual hull (:mod:`stratapose.tracking.hull`);
   its floor-plan blobs are the people.
2. Blobs are matched to the scene's ``[[people]]`` by height: the assignment that minimises
   the summed absolute difference between each person file's height and its blob's hull
   height (the hull overestimates a little, equally for everyone), plus, when people have
   colour models (``people/<id>.colour.npz``), ``colour_weight`` times the distance between
   their clothes' colours and the blob's (:mod:`stratapose.tracking.blob_colour`). A person
   without a blob is an error naming them.
3. Every person's particles start from wide priors: the blob's floor position (a few cm),
   any heading (uniform), a standing height (a few cm), limbs anywhere within a wide cone
   around hanging. The tracker then samples the same frame again and again with its
   hierarchical sampler and the ``overlap`` and ``edge-dt`` cues (colour needs a pose to build
   its model), the dynamics' noise annealed from ``start_scale`` down to ``end_scale``
   times its default over ``iterations`` steps (velocities off). The mean of the last step
   is the start pose.

No learned model, and the truth (``groundtruth.jsonl``, ``init.json``) is never read.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from stratapose.body.layout import JOINT_INDEX, JOINTS
from stratapose.errors import InputError
from stratapose.tracking.hull import Blob, blobs, carve, floor_frame
from stratapose.tracking.particles import ParticleSet

log = logging.getLogger(__name__)

__all__ = ["InitSettings", "InitResult", "find_people", "match_blobs", "standing_joints", "search_start_pose"]


@dataclass(frozen=True)
class InitSettings:
    """Settings of the search (defaults measured on synthetic takes).

    Attributes
    ----------
    particles : per person.
    iterations : annealing steps on the frame.
    start_scale, end_scale : the dynamics noise multiplier at the first and last step.
    position_sd : metres, the prior around the blob centre.
    limb_sd : metres, the prior of hands and feet around hanging.
    cell : metres, the hull's cell size.
    anatomy_weight : the weight of the search's prior cue (knees forward, elbows back).
    wide_fraction : the share of particles whose hands and feet start anywhere within reach.
    refine, refine_scale : steps re-annealing the pose found and its front-back twin, from
        ``refine_scale`` down to ``end_scale``.
    limb_restarts : searches of the limbs from their prior with the torso held (each kept
        only where it fits better).
    colour_weight : metres of height difference one unit of colour distance is worth when
        blobs are matched to people with colour models.
    """

    particles: int = 600
    iterations: int = 30
    start_scale: float = 4.0
    end_scale: float = 0.5
    position_sd: float = 0.05
    limb_sd: float = 0.15
    cell: float = 0.05
    anatomy_weight: float = 0.5
    wide_fraction: float = 0.5
    refine: int = 15
    refine_scale: float = 2.0
    limb_restarts: int = 2
    colour_weight: float = 1.0


@dataclass(frozen=True)
class InitResult:
    """``init``'s answer: the frame object (all 15 joints of every person), the blobs found
    and the one matched to each person, and each person's confidence per part."""

    frame_object: dict
    blobs: list[Blob]
    matched: dict[str, Blob]
    confidence: dict[str, dict[str, float]]


def find_people(rig, silhouettes, up: str, cell: float = 0.05) -> list[Blob]:
    """The floor-plan blobs of one frame's silhouettes (tallest first)."""
    return blobs(carve(rig, silhouettes, up, cell=cell))


def match_blobs(people: list[tuple[str, float]], found: list[Blob], colour: np.ndarray | None = None,
                weight: float = 1.0, *, partial: bool = False, tolerance: float = np.inf) -> dict[str, Blob]:
    """Person id -> blob: the assignment minimising the summed |height difference| (metres)
    plus ``weight`` times the colour distances ``colour`` (people, blobs) when given
    (:mod:`stratapose.tracking.blob_colour`); exhaustive for up to 8 people.

    With ``partial`` (re-acquisition) a person may stay without a blob, and a pairing whose
    height difference exceeds ``tolerance`` is not made: the assignment matches as many
    people as it can, then has the least cost; the people left without a blob are not in the
    answer (no error).

    Raises
    ------
    InputError
        When there are fewer blobs than people (not ``partial``), naming the people left
        without one.
    """
    import itertools

    if partial:
        return _match_partial(people, found, colour, weight, tolerance)
    if len(found) < len(people):
        order = sorted(people, key=lambda p: -p[1])
        missing = [pid for pid, _ in order[len(found):]]
        raise InputError(f"init: found {len(found)} people in the silhouettes' visual hull for {len(people)} in "
                         f"scene.toml; not found: {', '.join(missing)} (check the silhouettes with stratapose show, "
                         f"or give init.json)")
    if len(people) > 8:
        raise InputError(f"init: at most 8 people, got {len(people)}")
    best, best_cost = None, np.inf
    for perm in itertools.permutations(range(len(found)), len(people)):
        cost = sum(abs(found[j].height - h) for (_, h), j in zip(people, perm))
        if colour is not None:
            cost += weight * sum(colour[i, j] for i, j in enumerate(perm))
        if cost < best_cost - 1e-12:
            best, best_cost = perm, cost
    return {pid: found[j] for (pid, _), j in zip(people, best)}


def _match_partial(people, found: list[Blob], colour, weight: float, tolerance: float) -> dict:
    """:func:`match_blobs` with ``partial``: every person gets a distinct blob within
    ``tolerance`` of their height or none; most matches first, then the least cost (ties:
    the first found in order). Exhaustive up to 6 people, greedy by cost beyond."""
    def cost(i: int, j: int) -> float:
        c = abs(found[j].height - people[i][1])
        return c + (weight * float(colour[i, j]) if colour is not None else 0.0)

    options = [[j for j in range(len(found)) if abs(found[j].height - h) <= tolerance] for _, h in people]
    if len(people) > 6:
        pairs = sorted((cost(i, j), i, j) for i in range(len(people)) for j in options[i])
        taken_i, taken_j, out = set(), set(), {}
        for _, i, j in pairs:
            if i not in taken_i and j not in taken_j:
                taken_i.add(i)
                taken_j.add(j)
                out[people[i][0]] = found[j]
        return out
    best: list = [(-1, np.inf), {}]

    def visit(i: int, used: frozenset, chosen: dict, n: int, total: float) -> None:
        if i == len(people):
            if n > best[0][0] or (n == best[0][0] and total < best[0][1] - 1e-12):
                best[0], best[1] = (n, total), dict(chosen)
            return
        for j in options[i]:
            if j not in used:
                chosen[i] = j
                visit(i + 1, used | {j}, chosen, n + 1, total + cost(i, j))
                del chosen[i]
        visit(i + 1, used, chosen, n, total)

    visit(0, frozenset(), {}, 0, 0.0)
    return {people[i][0]: found[j] for i, j in best[1].items()}


def standing_joints(person, centre: np.ndarray, heading: np.ndarray, floor) -> np.ndarray:
    """World joints (N, 15, 3) of a person standing upright on ``centre`` (N, 3) floor points,
    facing ``heading`` (N,) radians in the floor plane, arms and legs hanging straight."""
    heading = np.asarray(heading, float)
    n = heading.shape[0]
    fwd = np.cos(heading)[:, None] * floor.e1 + np.sin(heading)[:, None] * floor.e2  # torso +z
    up = np.broadcast_to(floor.up, (n, 3))
    left = np.cross(up, fwd)  # torso +x = y cross z
    R = np.stack([left, up, fwd], axis=-1)  # torso axes -> world (columns)
    L = person.lengths
    leg = (L["thigh"] + L["shin"]) * 0.99
    ankle_up = 1.7 * person.radii["foot"][2]  # the ankle above the sole
    centre_h = ankle_up + leg + 0.5 * L["torso"]
    local = np.zeros((15, 3))
    for name, p in person.torso_joints().items():
        local[JOINT_INDEX[name]] = p
    arm = (L["upper_arm"] + L["forearm"]) * 0.97
    for side in ("l", "r"):
        sh = local[JOINT_INDEX[f"{side}_shoulder"]]
        out = np.sign(sh[0]) * 0.04
        local[JOINT_INDEX[f"{side}_elbow"]] = sh + np.array([out * 0.5, -L["upper_arm"], -0.01])
        local[JOINT_INDEX[f"{side}_wrist"]] = sh + np.array([out, -arm, 0.0])
        hip = local[JOINT_INDEX[f"{side}_hip"]]
        local[JOINT_INDEX[f"{side}_knee"]] = hip + np.array([0.0, -L["thigh"], 0.02])
        local[JOINT_INDEX[f"{side}_ankle"]] = hip + np.array([0.0, -leg, 0.0])
    origin = np.asarray(centre, float) + centre_h * floor.up
    return np.einsum("nij,kj->nki", R, local) + origin[:, None, :]


def _prior_joints(person, blob: Blob, floor, n: int, rng: np.random.Generator, s: InitSettings) -> np.ndarray:
    """(n, 15, 3) joints drawn from the wide prior around ``blob``: any heading, the blob's
    position, a standing height; per limb, half the particles near hanging (``limb_sd``) and
    half with the hand or foot anywhere within the limb's reach (uniform directions, the
    distance from 40 % to full reach), so that raised or spread arms can be found."""
    heading = rng.uniform(0.0, 2 * np.pi, n)
    centre = blob.centre + rng.normal(0.0, s.position_sd, (n, 1)) * floor.e1 \
        + rng.normal(0.0, s.position_sd, (n, 1)) * floor.e2
    joints = standing_joints(person, centre, heading, floor)
    joints += rng.normal(0.0, 0.03, (n, 1, 1)) * floor.up  # standing height
    L = person.lengths
    for side in ("l", "r"):
        for root, mid, end, reach, sd in ((f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist",
                                           L["upper_arm"] + L["forearm"], s.limb_sd),
                                          (f"{side}_hip", f"{side}_knee", f"{side}_ankle",
                                           L["thigh"] + L["shin"], 0.5 * s.limb_sd)):
            k, m, r = JOINT_INDEX[end], JOINT_INDEX[mid], JOINT_INDEX[root]
            near = joints[:, k] + rng.normal(0.0, sd, (n, 3))
            d = rng.normal(size=(n, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            if "hip" in root:  # feet stay below the hips
                d = np.where((d @ floor.up)[:, None] > 0, d - 2 * (d @ floor.up)[:, None] * floor.up, d)
            far = joints[:, r] + d * (reach * rng.uniform(0.4, 0.98, (n, 1)))
            wide = rng.random(n) < s.wide_fraction
            joints[:, k] = np.where(wide[:, None], far, near)
            joints[:, m] = 0.5 * (joints[:, r] + joints[:, k])  # the swivel comes from the model's IK
    return joints


class AnatomyCue:
    """The search's prior as a cue. For each limb part with a swivel (an ``angle`` group):
    how far the swivel is beyond ``free`` radians from 0 (the knee's forward, the elbow's
    backward side), over the rest of the half turn; and with several people, the fraction of
    the part's segment origins (elbow, wrist, knee, ...) inside another person's torso (a
    cylinder of radius ``torso_radius`` about their mean torso axis). Other parts abstain.

    Front and back of a standing person give nearly the same silhouettes, and an arm inside
    another person's body is hidden in the union of the silhouettes: without this prior the
    search may settle facing backwards with its knees bent the wrong way, or with a hand in
    a neighbour's chest."""

    def __init__(self, context, settings) -> None:
        self.layout = context.layout
        self.free = float(settings.get("free", 0.6))
        self.torso_radius = float(settings.get("torso_radius", 0.17))
        self.angle = {g.part: g.index[0] for g in self.layout.groups if g.kind == "angle"}
        self.root = self.layout.layers[0]
        self.t_idx = next((list(g.index) for g in self.layout.groups if g.kind == "translation"), None)
        self.r_idx = next((list(g.index) for g in self.layout.groups if g.kind == "rotation" and g.part in self.root),
                          None)
        self.half = [0.5 * b.person.lengths["torso"] + 0.1 for b in context.bodies]

    def prepare_frame(self, data) -> None:
        pass

    def _torsos(self, params: np.ndarray):
        """Per person, the mean torso centre (3,) and axis (3,) of its particles."""
        from stratapose.geometry.rotation import rotvec_to_matrix

        out = []
        for q in range(params.shape[0]):
            c = params[q][:, self.t_idx].mean(axis=0)
            axis = rotvec_to_matrix(params[q][:, self.r_idx])[:, :, 1].mean(axis=0)
            out.append((c, axis / max(np.linalg.norm(axis), 1e-12)))
        return out

    def evaluate(self, batch):
        from stratapose.plugin.protocols import ABSTAIN

        people, n = batch.params.shape[:2]
        L = len(batch.parts)
        sums = np.zeros((people, n, L), np.float32)
        counts = np.full((people, n, L), ABSTAIN, np.float32)
        torsos = self._torsos(batch.params) if people > 1 and self.t_idx and self.r_idx else None
        T = batch.transforms if torsos is not None else None
        for j, part in enumerate(batch.parts):
            if part not in self.angle:
                continue
            a = np.angle(np.exp(1j * batch.params[..., self.angle[part]]))  # wrapped to (-pi, pi]
            cost = np.clip((np.abs(a) - self.free) / (np.pi - self.free), 0.0, 1.0)
            if torsos is not None:
                segs = [k for k in self.layout.part_segments(part) if self.layout.segment_parent[k] >= 0]
                X = np.asarray(T[:, :, segs, 9:12], float)  # (people, N, s, 3) segment origins
                inside = np.zeros(X.shape[:3], bool)
                for q, (c, axis) in enumerate(torsos):
                    d = X - c
                    along = d @ axis
                    radial = np.linalg.norm(d - along[..., None] * axis, axis=-1)
                    hit = (radial < self.torso_radius) & (np.abs(along) < self.half[q])
                    hit[q] = False  # a person's own torso is not another's
                    inside |= hit
                cost = 0.5 * cost + 0.5 * inside.mean(axis=2)
            sums[..., j] = cost
            counts[..., j] = 1.0
        return sums, counts


def search_registry(strict: bool = False):
    """The plugin registry with the search's ``init-anatomy`` prior cue added."""
    import types

    from stratapose.plugin.hookspecs import hookimpl
    from stratapose.plugin.records import CueRecord
    from stratapose.plugin.registry import load_registry

    @hookimpl
    def stratapose_register_cues():
        return [CueRecord(name="init-anatomy", factory=AnatomyCue,
                          description="the start-pose search's prior: knees forward, elbows backward")]

    plugin = types.SimpleNamespace(stratapose_register_cues=stratapose_register_cues)
    return load_registry(strict=strict, extra_plugins=[("stratapose.init-search", plugin)])


def search_config(cfg: dict[str, Any], settings: InitSettings) -> dict[str, Any]:
    """The tracker config of the search: the run's, with the silhouette cues only, the search's
    particle count, no velocities and no recovery or re-acquisition."""
    out = copy.deepcopy(cfg)
    out["tracker"]["particles"] = int(settings.particles)
    out["tracker"]["cues"] = ([c for c in out["tracker"]["cues"] if c != "colour"] or ["overlap", "edge-dt"]) \
        + ["init-anatomy"]
    out["weights"]["init-anatomy"] = float(settings.anatomy_weight)
    out["tracker"]["lost_patience"] = 10 ** 6  # no recovery widening during the search
    out["tracker"]["reacquire_patience"] = 0  # nor re-acquisition: the search is one
    dyn = out["tracker"]["dynamics"]
    if dyn == "paper":
        out["dynamics"].setdefault("paper", {})
        out["dynamics"]["paper"]["velocity_damping"] = 0.0
        out["dynamics"]["paper"]["torso_velocity_damping"] = 0.0
    return out


def _colour_costs(scene, images, sils, hull, found: list[Blob]) -> np.ndarray | None:
    """(people, blobs) colour distances when some person has ``people/<id>.colour.npz`` in the
    scene folder, else None."""
    from pathlib import Path

    from stratapose.tracking.blob_colour import blob_colour_costs, load_signature

    folder = getattr(scene, "folder", None)
    if folder is None or len(found) < 2:
        return None
    people = [load_signature(Path(folder) / "people" / f"{sp.id}.colour.npz") for sp in scene.people]
    if all(p is None for p in people):
        return None
    log.info("init: blobs matched by height and by the colour models of %s",
             ", ".join(sp.id for sp, p in zip(scene.people, people) if p is not None))
    return blob_colour_costs(scene.rig, images, sils, hull, found, people)


def search_start_pose(scene, cfg: dict[str, Any], *, frame: int | None = None, seed: int = 0,
                      settings: InitSettings | None = None, backend: str = "auto", device: str | None = None,
                      threads: int | None = None, registry: Any = None) -> InitResult:
    """Find every person of ``scene`` at ``frame`` (default its first frame).

    Parameters
    ----------
    scene : Scene
        A loaded scene (``init.json`` not needed; never read here).
    cfg : the effective tracker config (its body model and cues are used).
    seed : the search's random seed.

    Returns
    -------
    InitResult
    """
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes
    from stratapose.tracking.tracker import Tracker

    s = settings or InitSettings()
    frame = scene.frames[0] if frame is None else int(frame)
    if frame not in scene.frames:
        raise InputError(f"--frame {frame}: not a frame of the scene (frames {scene.frames.start}.."
                         f"{scene.frames.stop - 1})")
    floor = floor_frame(scene.up)
    with FrameReader(scene) as reader:
        images = reader.read(frame)
        sils = Silhouettes(scene, reader).masks(frame, images)
    hull = carve(scene.rig, sils, scene.up, cell=s.cell)
    found = blobs(hull)
    colour = _colour_costs(scene, images, sils, hull, found)
    matched = match_blobs([(p.id, p.person.height) for p in scene.people], found, colour, s.colour_weight)
    log.info("init: %d people in the visual hull at frame %d: %s", len(found), frame,
             ", ".join(f"{pid} at {np.round(b.centre, 2).tolist()} ({b.height:.2f} m)" for pid, b in matched.items()))
    rng = np.random.default_rng(seed)
    standing = {sp.id: standing_joints(sp.person, matched[sp.id].centre[None], np.zeros(1), floor)[0]
                for sp in scene.people}
    seed_obj = _frame_object(frame, {pid: j for pid, j in standing.items()})
    search_scene = dataclasses.replace(scene, init=seed_obj)
    tracker = Tracker(search_scene, search_config(cfg, s), backend=backend, device=device, threads=threads,
                      seed=seed, registry=registry or search_registry())
    with tracker:
        tracker.setup()
        for p, sp in enumerate(scene.people):  # the wide priors
            draw = _prior_params(tracker, p, sp.person, matched[sp.id], floor, rng, s)
            tracker.sets[p].params[:] = tracker.bodies[p].constrain(draw, None)
        _, images, sils, packed, _ = tracker._load(frame)
        est, _ = _anneal(tracker, (float(x) for x in np.geomspace(s.start_scale, s.end_scale, s.iterations)),
                         frame, images, sils, packed)
        # front and back: refine the pose found and its twin (left and right swapped, the
        # heading turned), keep for each person the one that fits better
        runs = []
        for twin in (False, True):
            if twin:
                for p, pid in enumerate(tracker.ids):
                    body = tracker.bodies[p]
                    x = body.constrain(np.asarray(body.params_from_joints(mirror_labels(est[pid]["joints"][:15])[None]),
                                                  float), None)[0]
                    tracker.sets[p] = ParticleSet.at(x, s.particles, tracker.layout.n_parts, tracker.state_shapes)
            last, parts_score = _anneal(  # both re-annealed alike from mid noise
                tracker, (float(x) for x in np.geomspace(s.refine_scale, s.end_scale, s.refine)), frame, images,
                sils, packed, scored=3)
            runs.append((parts_score.sum(axis=1), last, [ps.copy() for ps in tracker.sets], parts_score))
        pick = [int(runs[1][0][p] > runs[0][0][p]) for p in range(len(tracker.ids))]
        log.info("init: %s", ", ".join(f"{pid} {'twin' if k else 'as found'} (log fit {runs[0][0][p]:.1f} / "
                                        f"{runs[1][0][p]:.1f})" for p, (pid, k) in enumerate(zip(tracker.ids, pick))))
        tracker.sets = [runs[pick[p]][2][p].copy() for p in range(len(tracker.ids))]
        best_score = np.stack([runs[pick[p]][3][p] for p in range(len(tracker.ids))])  # (people, parts)
        est = {pid: runs[pick[p]][1][pid] for p, pid in enumerate(tracker.ids)}
        # the limbs again from their wide prior with the torso held: an arm or leg caught in a
        # wrong place (behind the body, crossed, reaching into another person) gets more
        # chances; each restart is kept only for the people it fits better
        for _ in range(s.limb_restarts):
            best_score = _restart_limbs(tracker, scene, matched, floor, rng, s, frame, images, sils, packed,
                                        best_score, est)
    obj = _frame_object(frame, {pid: e["joints"][:15] for pid, e in est.items()})
    conf = {pid: {part: float(c) for part, c in zip(tracker.layout.parts, e["confidence"])} for pid, e in est.items()}
    return InitResult(obj, found, matched, conf)


def _prior_params(tracker, p: int, person, blob: Blob, floor, rng: np.random.Generator,
                  s: InitSettings) -> np.ndarray:
    """Person ``p``'s parameters (particles, P) drawn from the wide prior (not constrained)."""
    joints = _prior_joints(person, blob, floor, s.particles, rng, s)
    return np.asarray(tracker.bodies[p].params_from_joints(joints), float)


def _anneal(tracker, scales, frame: int, images, sils, packed, scored: int = 0) -> tuple[dict, np.ndarray]:
    """Track ``frame`` once per noise scale (a float or (parts,) per part); returns the last
    estimates and the summed log confidence (people, parts) of the last ``scored`` steps."""
    scales = list(scales)
    score = np.zeros((len(tracker.ids), tracker.layout.n_parts))
    last = None
    for k, scale in enumerate(scales):
        tracker.noise_scale = scale
        last = tracker.track_frame(frame, images, sils, packed)
        if k >= len(scales) - scored:
            score += np.log(np.maximum(np.stack([last[pid]["confidence"] for pid in tracker.ids]), 1e-9))
    return last, score


def mirror_labels(joints: np.ndarray) -> np.ndarray:
    """The 15 joints (15, 3) with every left and right label swapped (the same points: the
    pose's front-back twin, turned half round with its limbs relabelled)."""
    out = np.array(joints, float, copy=True)
    for k, name in enumerate(JOINTS):
        if name.startswith("l_"):
            out[k], out[JOINT_INDEX["r_" + name[2:]]] = joints[JOINT_INDEX["r_" + name[2:]]], joints[k]
    return out


def _frame_object(frame: int, joints: dict[str, np.ndarray]) -> dict:
    return {"frame": int(frame), "people": {pid: {"joints": {name: [float(x) for x in j[k]] for k, name in
                                                             enumerate(JOINTS)}} for pid, j in joints.items()}}


def _restart_limbs(tracker, scene, matched, floor, rng, s: InitSettings, frame, images, sils, packed,
                   best: np.ndarray, est: dict) -> np.ndarray:
    """One limb restart (see :func:`search_start_pose`): the limbs drawn again from their
    prior with the torso held, annealed; each limb part is kept from the restart only where
    its own fitness improved (the limbs are independent given the torso). Updates ``est`` and
    the tracker's sets; returns the new best per-part scores (people, parts)."""
    from stratapose.tracking.estimate import mean_pose

    layout = tracker.layout
    kept = [ps.copy() for ps in tracker.sets]
    root = list(layout.layers[0])
    limbs = [part for part in range(layout.n_parts) if part not in root]
    cols = [c for part in limbs for c in layout.part_params(part)]
    for p, sp in enumerate(scene.people):
        draw = _prior_params(tracker, p, sp.person, matched[sp.id], floor, rng, s)
        x = tracker.sets[p].params.copy()
        x[:, cols] = draw[:, cols]
        tracker.sets[p].params[:] = tracker.bodies[p].constrain(x, None)
    is_root = np.isin(np.arange(layout.n_parts), root)
    last, score = _anneal(tracker, (np.where(is_root, s.end_scale, x) for x in
                                    np.geomspace(s.start_scale, s.end_scale, s.iterations)),
                          frame, images, sils, packed, scored=3)
    out = best.copy()
    for p, pid in enumerate(tracker.ids):
        new, old = tracker.sets[p], kept[p]
        better = [part for part in limbs if score[p, part] > best[p, part]]
        for part in limbs:
            if part in better:
                out[p, part] = score[p, part]
                continue
            pc = list(layout.part_params(part))
            new.params[:, pc] = old.params[:, pc]
            new.fitness[:, part] = old.fitness[:, part]
            for key, owner in tracker.state_parts.items():
                if owner == part:
                    new.state[key] = old.state[key]
        body = tracker.bodies[p]
        x = body.constrain(mean_pose(layout, new)[None], None)[0]
        conf = np.where(np.isin(np.arange(layout.n_parts), better), last[pid]["confidence"], est[pid]["confidence"])
        est[pid] = {**est[pid], "params": x, "joints": np.asarray(body.joints(x), float), "confidence": conf}
        tracker.estimates[p] = x
        log.info("init: limbs re-searched for %s: kept %s", pid,
                 ", ".join(layout.parts[q] for q in better) or "none")
    return out
