"""The tracker: every person of a scene, frame by frame, by hierarchical stochastic sampling.

It wires the scene (cameras, frames, silhouettes), the registry's body model,
dynamics and cues, and the fixed sampling driver (:mod:`stratapose.tracking.sampling`).
Frames are decoded, segmented and packed in a background thread while the
previous frame is tracked; the occluder depth maps, which need the previous
frame's estimate, are added once it exists.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from stratapose.backends.factory import make_backend
from stratapose.backends.costs import CueSums, part_costs, total_cost
from stratapose.backends.depth import OccluderBuffer, body_maps, occluders_from_body, splat_spacing
from stratapose.backends.packing.frame import pack_frame
from stratapose.backends.packing.scene import build_scene_inputs
from stratapose.backends.settings import CueSettings
from stratapose.geometry.rotation import rotvec_to_matrix
from stratapose.plugin.context import CueContext, FrameData, ParticleBatch, check_cue_output
from stratapose.errors import InputError, PluginError, StrataposeError
from stratapose.tracking.estimate import mean_pose
from stratapose.scene.reader import FrameReader
from stratapose.body.layout import PARTS
from stratapose.tracking.particles import STATE_KEYS, ParticleSet
from stratapose.plugin.registry import Registry, load_registry
from stratapose.tracking.resampling import get_resampler
from stratapose.tracking.sampling import sample_frame
from stratapose.scene.model import Scene
from stratapose.scene.segmentation.silhouettes import Silhouettes

log = logging.getLogger(__name__)

STAGES = ("decode", "segmentation", "maps", "kernels", "sampling", "output")
EDGE_CUES = ("edge", "edge-dt")
OCCLUDER_POINTS = 400  # surface points per part splatted into the occluder depth maps
BODY_MAP_POINTS = 1000  # surface points per part splatted into the body maps


def torso_transforms_builder(params: np.ndarray):
    """For the torso layer: a function giving (people, N, 13, 12) float32 transforms with only
    segment 0 (the torso frame: rotation exp(params[3:6]), origin params[0:3], by the
    parameter layout every body model keeps) filled and the other segments zero."""
    def build() -> np.ndarray:
        out = np.zeros(params.shape[:2] + (13, 12), np.float32)
        out[:, :, 0, :9] = rotvec_to_matrix(params[..., 3:6]).reshape(params.shape[:2] + (9,))
        out[:, :, 0, 9:] = params[..., 0:3]
        return out

    return build


def cue_settings(cfg: dict[str, Any]) -> CueSettings:
    """The built-in cues' thresholds from ``[cue.*]`` and ``tracker.occlusion_margin``."""
    known = {
        "overlap": {"k_contour"},
        "edge": {"t_max"},
        "edge-dt": {"t_max"},
        "colour": {"reading", "k_black", "k_colour", "k_hue", "k_saturation"},
    }
    kw: dict[str, Any] = {"occlusion_margin": float(cfg["tracker"]["occlusion_margin"])}
    for cue, keys in known.items():
        sub = cfg["cue"].get(cue, {})
        bad = set(sub) - keys
        if bad:
            raise InputError(f"config [cue.{cue}]: unknown keys {sorted(bad)}; expected some of {sorted(keys)}")
        for k, v in sub.items():
            kw["colour_reading" if k == "reading" else k] = v
    return CueSettings(**kw)


def cue_weight(cfg: dict[str, Any], cue: str) -> float:
    key = "edge" if cue in EDGE_CUES else cue
    return float(cfg["weights"].get(key, 1.0))


class Tracker:
    """Tracks every person of ``scene`` with the effective config ``cfg``.

    Parameters
    ----------
    scene : a loaded scene.
    cfg : the effective config (:func:`stratapose.tracking.config.load_config`).
    backend, device, threads : cue backend selection (``auto``, ``opencl``, ``numpy``).
    seed : the run's random seed (one ``numpy.random.Generator``).
    registry : plugin registry (default: built-ins and entry points).
    """

    def __init__(self, scene: Scene, cfg: dict[str, Any], *, backend: str = "auto", device: str | None = None,
                 threads: int | None = None, seed: int = 0, registry: Registry | None = None) -> None:
        self.scene = scene
        self.cfg = cfg
        t = cfg["tracker"]
        self.registry = registry or load_registry(strict=bool(t["strict_plugins"]))
        self.n = int(t["particles"])
        self.rng = np.random.default_rng(seed)
        self.resampler = get_resampler(t["resampler"])
        names = tuple(t["cues"])
        if len(set(names)) != len(names):
            raise InputError(f"config tracker.cues names a cue twice: {list(names)}")
        if all(e in names for e in EDGE_CUES):
            raise InputError("config tracker.cues: choose one of 'edge' and 'edge-dt', not both")
        self.cue_records = [self.registry.cue(c) for c in names]
        weight_keys = {"edge" if c in EDGE_CUES else c for c in names}
        for key in cfg["cue"]:
            if key not in names:
                log.warning("config [cue.%s]: %r is not in tracker.cues %s; ignored", key, key, list(names))
        for key in cfg["weights"]:
            if key not in weight_keys and key not in ("overlap", "edge", "colour"):
                log.warning("config [weights] %s: %r is not in tracker.cues %s; ignored", key, key, list(names))
        self.cue_names = names
        body_rec = self.registry.body_model(t["body_model"])
        self.persons = [sp.person for sp in scene.people]
        self.ids = [sp.id for sp in scene.people]
        self.bodies = [body_rec.factory(p) for p in self.persons]
        dyn_rec = self.registry.dynamics(t["dynamics"])
        self.dynamics = dyn_rec.factory(cfg["dynamics"].get(t["dynamics"], {}), fps=scene.fps)
        self.settings = cue_settings(cfg)
        self.backend = make_backend(backend, self.settings, device=device, threads=threads)
        self.occlusion = bool(t["occlusion"]) and len(self.persons) > 1
        self.self_occlusion = bool(t["self_occlusion"])
        self.weights = {c: cue_weight(cfg, c) for c in names}
        self.timings = {s: 0.0 for s in STAGES}
        self.reader = FrameReader(scene)
        self.silhouettes = Silhouettes(scene, self.reader)
        self.sets: list[ParticleSet] = []
        self.estimates: list[np.ndarray] = []
        self.lost = np.zeros((len(self.persons), 5), bool)
        self.lost_run = np.zeros((len(self.persons), 5), np.int64)  # consecutive frames lost
        self.cues: list[Any] = []
        self._body_cache: dict[int, tuple[list, list, list]] = {}
        self._occluder_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._occ_buffer: OccluderBuffer | None = None
        self.colour_models: list = []
        self.built_colour: list[bool] = []  # per person: built at the init frame (not read)

    # -- set-up -------------------------------------------------------------------------
    def setup(self, colour_models: list | None = None) -> None:
        """Key the init frame (chroma thresholds come from it), fit the init poses, build
        the colour models (unless given) and the per-scene inputs, make the cues."""
        f0 = self.scene.init_frame
        images = self.reader.read(f0)
        self.silhouettes.masks(f0, images)  # the keyer's thresholds are estimated here, once
        joints = self.scene.init_joints()
        self.init_params = [body.inverse(j) for body, j in zip(self.bodies, joints)]
        if "colour" in self.cue_names and colour_models is None:
            colour_models = self._colour_models(images)
        edge = any(c in EDGE_CUES for c in self.cue_names)
        inputs = build_scene_inputs(self.scene.rig, self.persons,
                                    colour_models if "colour" in self.cue_names else None, rings=edge)
        self.backend.set_scene(inputs)
        ctx = CueContext(
            rig=self.scene.rig, persons=self.persons, person_ids=self.ids, fps=self.scene.fps,
            backend=self.backend, cl_context=getattr(self.backend, "ctx", None),
            cl_queue=getattr(self.backend, "queue", None), cue_names=self.cue_names,
        )
        self.cues = []
        for rec in self.cue_records:
            try:
                self.cues.append(rec.factory(ctx, dict(self.cfg["cue"].get(rec.name, {}))))
            except StrataposeError:
                raise
            except Exception as exc:
                raise PluginError(f"cue {rec.name!r} ({self._dist('cues', rec.name)}): its factory failed: "
                                  f"{type(exc).__name__}: {exc}") from exc
        self.sets = [ParticleSet.at(p, self.n) for p in self.init_params]
        self.estimates = [p.copy() for p in self.init_params]
        for body in self.bodies:  # the surface grids of the maps once, here, not in the first frame
            if self.self_occlusion:
                self._body_surface(body)
            elif self.occlusion:
                self._occluder_surface(body)

    def _dist(self, kind: str, name: str) -> str:
        reg = self.registry.kinds.get(kind, {}).get(name)
        return f"distribution {reg.distribution}" if reg else "unknown distribution"

    def colour_path(self, pid: str):
        """``people/<id>.colour.npz`` in the scene folder (conventions, person file)."""
        return self.scene.folder / "people" / f"{pid}.colour.npz"

    def _colour_models(self, images) -> list:
        """Each person's colour model from ``people/<id>.colour.npz`` when present, else built
        from the init frame's images and poses (a z-buffer of every person's posed body)."""
        from stratapose.backends.colour_model import ColourModel, build_colour_models

        models = [ColourModel.load(self.colour_path(pid)) if self.colour_path(pid).is_file() else None
                  for pid in self.ids]
        self.built_colour = [m is None for m in models]
        if any(self.built_colour):
            poses = [tuple(a[0] for a in body.segment_frames(p[None])) for body, p in zip(self.bodies, self.init_params)]
            built = build_colour_models(self.scene.rig, images, self.persons, poses)
            models = [b if m is None else m for m, b in zip(models, built)]
        self.colour_models = models
        return models

    def save_colour_models(self) -> list:
        """Write the colour models built at the init frame as ``people/<id>.colour.npz``;
        returns the paths written (a file that was read is not rewritten)."""
        written = []
        for pid, model, built in zip(self.ids, self.colour_models, self.built_colour):
            if built:
                written.append(model.save(self.colour_path(pid)))
        return written

    # -- state for resume ---------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        out = {"lost": self.lost.copy(), "lost_run": self.lost_run.copy()}
        for pid, s, e in zip(self.ids, self.sets, self.estimates):
            for k, v in s.state().items():
                out[f"{pid}/{k}"] = v
            out[f"{pid}/estimate"] = e
        return out

    def restore(self, state: dict[str, np.ndarray], rng_state: dict) -> None:
        self.lost = np.array(state["lost"], bool)
        self.lost_run = np.array(state["lost_run"], np.int64)
        self.sets = [ParticleSet.from_state({k: state[f"{pid}/{k}"] for k in STATE_KEYS}) for pid in self.ids]
        self.estimates = [np.array(state[f"{pid}/estimate"], float) for pid in self.ids]
        self.rng.bit_generator.state = rng_state

    # -- per frame ------------------------------------------------------------------------
    def _load(self, frame: int) -> tuple[int, list, list, Any, dict[str, float]]:
        """Decode, segment and pack one frame (runs in the background thread)."""
        t0 = time.perf_counter()
        images = self.reader.read(frame)
        t1 = time.perf_counter()
        sils = self.silhouettes.masks(frame, images)
        t2 = time.perf_counter()
        want_colour = "colour" in self.cue_names
        inputs = pack_frame(self.backend.scene.cameras, sils, images if want_colour else None,
                            distance="edge-dt" in self.cue_names)
        t3 = time.perf_counter()
        return frame, images, sils, inputs, {"decode": t1 - t0, "segmentation": t2 - t1, "maps": t3 - t2}

    def _occluders(self) -> tuple[list, np.ndarray]:
        """Per person, per camera depth maps of the other people's previous estimates, and
        the same maps packed as ``FrameInputs.occ`` (people, sum over cameras of h w) float32
        (the maps are views of it; one persistent buffer, see ``depth.OccluderBuffer``)."""
        pts = []
        for body, est in zip(self.bodies, self.estimates):
            R, t = body.segment_frames(est[None])
            points, g = self._occluder_surface(body)
            pts.append(np.einsum("mij,mj->mi", R[0, g], points) + t[0, g])
        if self._occ_buffer is None:
            self._occ_buffer = OccluderBuffer(self.scene.rig, len(pts))
        return self._occ_buffer.update(pts, spacing=0.03)

    def _occluder_surface(self, body) -> tuple[np.ndarray, np.ndarray]:
        """The body's occluder surface points (M, 3) in segment coordinates and their segment
        indices (M,) int64, all parts concatenated; computed once per body."""
        cache = self._occluder_cache
        if id(body) not in cache:
            surf = body.surface(OCCLUDER_POINTS)
            cache[id(body)] = (np.concatenate([s.points for s in surf]),
                               np.concatenate([s.segment.astype(np.int64) for s in surf]))
        return cache[id(body)]

    def _body_surface(self, body) -> tuple[list, list, list]:
        """Per part: the body-map surface points (M, 3) in segment coordinates, their segment
        indices (M,) and the splat spacing; computed once per body."""
        cache = self._body_cache
        if id(body) not in cache:
            surf = body.surface(BODY_MAP_POINTS)
            cache[id(body)] = ([s.points for s in surf], [s.segment.astype(np.int64) for s in surf],
                               [splat_spacing(s.points) for s in surf])
        return cache[id(body)]

    def _body_maps(self) -> np.ndarray:
        """Body maps (people, n_pix) uint32 of every person's previous estimate (depth.body_maps)."""
        parts, spacing = [], []
        for body, est in zip(self.bodies, self.estimates):
            R, t = body.segment_frames(est[None])
            pts, segs, sp = self._body_surface(body)
            parts.append([np.einsum("mij,mj->mi", R[0, g], p) + t[0, g] for p, g in zip(pts, segs)])
            spacing.append(sp)
        return body_maps(self.scene.rig, parts, spacing)

    def _evaluate(self, params_list, layer: str) -> np.ndarray:
        parts = (0,) if layer == "A" else (1, 2, 3, 4)
        t0 = time.perf_counter()
        params = np.stack(params_list)

        def full() -> np.ndarray:
            return np.ascontiguousarray(np.stack([b.transforms(p) for b, p in zip(self.bodies, params_list)]),
                                        np.float32)

        build_parts = torso_transforms_builder(params) if parts == (0,) else None
        batch = ParticleBatch(layer, parts, params, build=full, build_parts=build_parts)
        costs = {}
        C = len(self.scene.rig)
        for cue, rec in zip(self.cues, self.cue_records):
            try:
                out = cue.evaluate(batch)
            except StrataposeError:
                raise
            except Exception as exc:
                raise PluginError(f"cue {rec.name!r} ({self._dist('cues', rec.name)}): evaluate failed on layer "
                                  f"{layer}: {type(exc).__name__}: {exc}") from exc
            costs[rec.name] = part_costs(CueSums(*check_cue_output(rec.name, out, batch, rec.per_camera, C)))
        total = total_cost(costs, self.weights)  # C = sum of lambda * cost, in the config's cue order
        beta = np.array([float(self.cfg["beta"][PARTS[p]]) for p in parts])
        self.timings["kernels"] += time.perf_counter() - t0
        return -np.square(beta[None, :, None] * total)

    def _recovery_scales(self) -> list[np.ndarray]:
        """Per person (N, 5) dynamics multipliers: a part lost for ``lost_patience`` frames in
        a row has a random ``lost_fraction`` of its particles propagated with ``lost_widen``
        times the noise, so it can be found again while the rest keep tracking."""
        t = self.cfg["tracker"]
        out = []
        for p, s in enumerate(self.sets):
            scale = np.ones((s.n, 5))
            wide = self.lost_run[p] >= int(t["lost_patience"])
            if wide.any():
                pick = self.rng.random((s.n, 5)) < float(t["lost_fraction"])
                scale = np.where(pick & wide[None, :], float(t["lost_widen"]), 1.0)
            out.append(scale)
        return out

    def track_frame(self, frame: int, images, sils, inputs) -> dict[str, dict[str, Any]]:
        """Track one frame; returns the estimates per person id."""
        t0 = time.perf_counter()
        occ = None
        if self.self_occlusion:  # body maps of every person's previous estimate, and from them
            body = self._body_maps()  # the occluder maps
            inputs = dataclasses.replace(inputs, body=body)
            if self.occlusion:
                occ, packed = occluders_from_body(body, self.scene.rig)
                inputs = dataclasses.replace(inputs, occ=packed)
        elif self.occlusion:  # the occluder maps alone: one splat of each whole body (cheaper)
            occ, packed = self._occluders()
            inputs = dataclasses.replace(inputs, occ=packed)
        self.timings["maps"] += time.perf_counter() - t0
        data = FrameData(frame, images, sils, inputs, occ)
        self.registry.hook.stratapose_frame_start(frame=frame, data=data)
        for cue in self.cues:
            cue.prepare_frame(data)
        scales = self._recovery_scales()
        k0 = self.timings["kernels"]
        t1 = time.perf_counter()
        outcome = sample_frame(
            self.sets, self._evaluate, self.dynamics, self.resampler, self.rng,
            compromise_mode=self.cfg["tracker"]["compromise"], torso_scale=[s[:, 0] for s in scales],
            limb_scale=[s[:, 1:] for s in scales], constrain=lambda p, x: self.bodies[p].clamp(x),
            weight_exponent=float(self.cfg["tracker"]["weight_exponent"]),
        )
        self.timings["sampling"] += (time.perf_counter() - t1) - (self.timings["kernels"] - k0)
        self.sets = outcome.sets
        lost_f = float(self.cfg["tracker"]["lost_fitness"])
        self.lost = outcome.confidence < lost_f
        self.lost_run = np.where(self.lost, self.lost_run + 1, 0)
        result = {}
        self.estimates = []
        for p, (pid, body, s) in enumerate(zip(self.ids, self.bodies, self.sets)):
            est = body.clamp(mean_pose(s))
            self.estimates.append(est)
            result[pid] = {
                "joints": body.forward(est),
                "params": est,
                "confidence": outcome.confidence[p],
                "lost": [PARTS[k] for k in range(5) if self.lost[p, k]],
            }
        self.registry.hook.stratapose_frame_end(frame=frame, estimates=result)
        return result

    def run(self, frames: Iterable[int], emit: Callable[[int, dict], None]) -> int:
        """Track ``frames`` in order, calling ``emit(frame, estimates)`` after each; returns
        the number of frames tracked. Decoding runs one frame ahead in a background thread."""
        frames = list(frames)
        done = 0
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="stratapose-frames") as pool:
            future = pool.submit(self._load, frames[0]) if frames else None
            for i, frame in enumerate(frames):
                f, images, sils, inputs, times = future.result()
                for k, v in times.items():
                    self.timings[k] += v
                if i + 1 < len(frames):
                    future = pool.submit(self._load, frames[i + 1])
                estimates = self.track_frame(f, images, sils, inputs)
                t0 = time.perf_counter()
                emit(f, estimates)
                self.timings["output"] += time.perf_counter() - t0
                done += 1
        return done
