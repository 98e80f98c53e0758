"""The tracker: every person of a scene, frame by frame, by hierarchical stochastic sampling.

It wires the scene (cameras, frames, silhouettes), the registry's body model,
dynamics and cues, and the fixed sampling driver (:mod:`stratapose.tracking.sampling`).
Frames are decoded, segmented and packed in a background thread while the
previous frame is tracked; the occluder depth maps, which need the previous
frame's estimate, are added once it exists.
"""

from __future__ import annotations

import functools
import logging
import time
from pathlib import Path
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from stratapose.backends.compute import make_compute
from stratapose.backends.costs import CueSums, part_costs, total_cost, weighted_cost_abstaining
from stratapose.tracking.occlusion import OcclusionMaps
from stratapose.plugin.context import CueContext, DynamicsContext, FrameData, ParticleBatch, check_cue_output
from stratapose.errors import InputError, PluginError
from stratapose.tracking.budget import Budget, settings_from_config as budget_settings
from stratapose.tracking.estimate import mean_pose
from stratapose.tracking.lost import LostFlag, spreads
from stratapose.scene.reader import FrameReader
from stratapose.tracking.particles import ParticleSet
from stratapose.tracking.plugin_calls import PluginCalls
from stratapose.tracking.proposals import ImageProposals, settings_from_config
from stratapose.tracking.models import make_bodies, part_betas, state_layout
from stratapose.backends.opencl_env import check_not_forked
from stratapose.plugin.registry import Registry, load_registry
from stratapose.tracking.resampling import get_resampler
from stratapose.tracking.sampling import LayerFitness, sample_frame
from stratapose.scene.model import Scene
from stratapose.scene.segmentation.silhouettes import Silhouettes

log = logging.getLogger(__name__)

STAGES = ("decode", "segmentation", "maps", "kernels", "sampling", "reacquire", "output")
EDGE_CUES = ("edge", "edge-dt")


def cue_weight(cfg: dict[str, Any], cue: str) -> float:
    key = "edge" if cue in EDGE_CUES else cue
    return float(cfg["weights"].get(key, 1.0))


def _frozen(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


def _named_cue(registry: Registry, name: str):
    """The record of cue ``name``; an unknown name is bad input (exit 2)."""
    try:
        return registry.cue(name)
    except PluginError as exc:
        raise InputError(f"config tracker.cues: {exc}") from None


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
        self.calls = PluginCalls(self.registry)
        self.n = int(t["particles"])
        self.rng = np.random.default_rng(seed)
        self.seed = int(seed)  # the run's seed (re-acquisition derives its searches' generators from it)
        self.resampler = get_resampler(t["resampler"])
        names = tuple(t["cues"])
        if len(set(names)) != len(names):
            raise InputError(f"config tracker.cues names a cue twice: {list(names)}")
        if all(e in names for e in EDGE_CUES):
            raise InputError("config tracker.cues: choose one of 'edge' and 'edge-dt', not both")
        self.cue_records = [_named_cue(self.registry, c) for c in names]
        weight_keys = {"edge" if c in EDGE_CUES else c for c in names}
        for key in cfg["cue"]:
            if key not in names:
                log.warning("config [cue.%s]: %r is not in tracker.cues %s; ignored", key, key, list(names))
        for key in cfg["weights"]:
            if key not in weight_keys and key not in ("overlap", "edge", "colour"):
                known = sorted(weight_keys | {"overlap", "edge", "colour"})
                raise InputError(f"config [weights] {key}: not a cue of tracker.cues {list(names)} (a misspelt "
                                 f"cue name?); known weight keys: {known}")
        self.cue_names = names
        check_not_forked(backend)
        self.ids = [sp.id for sp in scene.people]
        self.bodies = make_bodies(self.calls, self.registry, cfg, t["body_model"], [sp.person for sp in scene.people])
        self.layout = self.bodies[0].layout
        self.persons = [b.person for b in self.bodies]
        self.beta = part_betas(cfg, self.layout)
        self.dynamics_name = t["dynamics"]
        dyn_rec = self.registry.dynamics(self.dynamics_name)
        dctx = DynamicsContext(fps=float(scene.fps), layout=self.layout, person_ids=tuple(self.ids))
        self.dynamics = self.calls.call("dynamics", self.dynamics_name, "its factory", dyn_rec.factory,
                                        dict(cfg["dynamics"].get(self.dynamics_name, {})), dctx)
        self.state_parts, self.state_shapes = state_layout(self.calls, self.dynamics_name, self.dynamics, self.layout)
        P = self.layout.n_params
        self._other_columns = [sorted(set(range(P)) - set(self.layout.layer_params(j)))
                               for j in range(len(self.layout.layers))]
        self.compute = make_compute(backend, device=device, threads=threads)
        self.occlusion = bool(t["occlusion"]) and len(self.persons) > 1
        self.self_occlusion = bool(t["self_occlusion"])
        self.weights = {c: cue_weight(cfg, c) for c in names}
        #: Multiplies the dynamics noise: a float, or (parts,) per part (the start-pose search
        #: anneals it; 1 in tracking).
        self.noise_scale: float | np.ndarray = 1.0
        self.timings = {s: 0.0 for s in STAGES}
        self.cue_timings = {c: 0.0 for c in names}
        self.reader = FrameReader(scene) if isinstance(scene, Scene) else scene
        self.silhouettes = Silhouettes(scene, self.reader)
        self.sets: list[ParticleSet] = []
        self.estimates: list[np.ndarray] = []
        n_parts = self.layout.n_parts
        self.lost = np.zeros((len(self.persons), n_parts), bool)
        self.lost_run = np.zeros((len(self.persons), n_parts), np.int64)  # consecutive frames lost
        #: The reported ``lost`` flag (its own rule, :mod:`stratapose.tracking.lost`); ``lost`` and
        #: ``lost_run`` above are the recovery trigger only.
        self.flag = LostFlag(t, (len(self.persons), n_parts))
        #: Per person: reported absent (not sampled, no occluder; ``{"absent": true}``).
        self.absent = np.zeros(len(self.persons), bool)
        self.reacquire = None
        if int(t["reacquire_patience"]) > 0:
            from stratapose.tracking.reacquire import Reacquisition

            self.reacquire = Reacquisition(self)
        self.limb_search = None
        if int(t["limb_search_patience"]) > 0:
            from stratapose.tracking.limb_search import LimbSearch

            self.limb_search = LimbSearch(self)
        bsettings = budget_settings(cfg["budget"])
        #: The adaptive particle budget (None when ``[budget] passes`` is 0).
        self.budget = Budget(bsettings, (len(self.persons), n_parts)) \
            if bsettings.active else None
        if self.budget is not None and not callable(getattr(self.dynamics, "perturb", None)):
            raise InputError(f"config [budget] passes = {bsettings.passes}: the dynamics {self.dynamics_name!r} "
                             f"({self.calls.origin('dynamics', self.dynamics_name)}) has no perturb method, which "
                             f"the budget's passes need; set passes = 0")
        self.cues: list[Any] = []
        self.occlusion_maps = OcclusionMaps(scene.rig, self.bodies, self.occlusion, self.self_occlusion)
        psettings = settings_from_config(cfg["proposals"])
        #: Limb proposals from the silhouettes (None when ``[proposals] fraction`` is 0).
        self.proposals = ImageProposals(psettings, scene.rig, self.layout) if psettings.active else None
        self.colour_models: list = []
        self.built_colour: list[bool] = []  # per person: built at the init frame (not read)

    def plugins_in_use(self) -> dict[str, dict[str, dict[str, str]]]:
        """Kind -> name -> {"distribution", "version"} of every plugin this run uses (run.json;
        ``--resume`` refuses when it differs)."""
        from stratapose.plugin.registry import distribution_version

        def entry(kind: str, name: str) -> dict[str, str]:
            reg = self.registry.kinds[kind][name]
            return {"distribution": reg.distribution, "version": distribution_version(reg.distribution)}

        return {"cues": {c: entry("cues", c) for c in self.cue_names},
                "dynamics": {self.dynamics_name: entry("dynamics", self.dynamics_name)},
                "body_models": {self.layout.name: entry("body_models", self.cfg["tracker"]["body_model"])}}

    def people_record(self) -> dict[str, dict[str, Any]]:
        """Per person id: body model name, parameter names, parts and the dimensions tracked
        (run.json)."""
        out = {}
        for pid, body in zip(self.ids, self.bodies):
            p = body.person
            out[pid] = {"body_model": self.cfg["tracker"]["body_model"], "params": list(body.layout.param_names),
                        "parts": list(body.layout.parts), "joints": list(body.layout.joints),
                        "height": p.height, "lengths": dict(p.lengths),
                        "radii": {k: list(v) for k, v in p.radii.items()}}
        return out

    # -- set-up -------------------------------------------------------------------------
    def setup(self, colour_models: list | None = None) -> None:
        """Key the init frame (chroma thresholds come from it), fit the init poses, build
        the colour models (unless given) and the per-scene inputs, make the cues."""
        f0 = self.scene.init_frame
        images = self.reader.read(f0)
        self.silhouettes.masks(f0, images)  # the keyer's thresholds are estimated here, once
        joints = self.scene.init_joints()
        P = self.layout.n_params
        self.init_params = []
        for body, j in zip(self.bodies, joints):
            x = self.calls.call("body_models", body.name, "params_from_joints", body.params_from_joints, j)
            self.init_params.append(self.calls.check_array("body_models", body.name, "params_from_joints",
                                                           np.asarray(x), (P,)))
        if "colour" in self.cue_names and colour_models is None:
            colour_models = self._colour_models(images)
        self.colour_models = list(colour_models) if colour_models is not None else []
        self.device = None
        if self.compute.backend == "opencl":
            from stratapose.plugin.opencl import DeviceFrame

            self.device = DeviceFrame.from_rig(self.compute.cl_context, self.compute.cl_queue, self.scene.rig)
        ctx = CueContext(
            rig=self.scene.rig, bodies=tuple(self.bodies), person_ids=tuple(self.ids), fps=float(self.scene.fps),
            cue_names=self.cue_names, compute=self.compute, config=self.cfg,
            colour_models=tuple(self.colour_models) if self.colour_models else tuple(None for _ in self.ids),
            device=self.device,
        )
        self.cues = [self.calls.call("cues", rec.name, "its factory", rec.factory, ctx,
                                     dict(self.cfg["cue"].get(rec.name, {}))) for rec in self.cue_records]
        self.sets = [ParticleSet.at(p, self.n, self.layout.n_parts, self.state_shapes) for p in self.init_params]
        self.estimates = [p.copy() for p in self.init_params]
        self.occlusion_maps.prepare()  # the surface grids of the maps once, here, not in the first frame

    def colour_path(self, pid: str):
        """``people/<id>.colour.npz`` in the scene folder (conventions, person file); None for
        a frame source without a folder."""
        folder = getattr(self.scene, "folder", None)
        return None if folder is None else Path(folder) / "people" / f"{pid}.colour.npz"

    def _colour_models(self, images) -> list:
        """Each person's colour model from ``people/<id>.colour.npz`` when present, else built
        from the init frame's images and poses (a z-buffer of every person's posed body)."""
        from stratapose.backends.colour_model import ColourModel, build_colour_models

        parts = self.layout.parts
        paths = [self.colour_path(pid) for pid in self.ids]
        models = [ColourModel.load(path, parts) if path is not None and path.is_file() else None for path in paths]
        self.built_colour = [m is None for m in models]
        if any(self.built_colour):
            poses = [tuple(a[0] for a in body.segment_frames(p[None])) for body, p in zip(self.bodies, self.init_params)]
            built = build_colour_models(self.scene.rig, images, self.bodies, poses)
            models = [b if m is None else m for m, b in zip(models, built)]
        self.colour_models = models
        return models

    def save_colour_models(self) -> list:
        """Write the colour models built at the init frame as ``people/<id>.colour.npz``;
        returns the paths written (a file that was read is not rewritten)."""
        written = []
        for pid, model, built in zip(self.ids, self.colour_models, self.built_colour):
            if built and self.colour_path(pid) is not None:
                written.append(model.save(self.colour_path(pid), self.layout.parts))
        return written

    # -- state for resume ---------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        out = {"lost": self.lost.copy(), "lost_run": self.lost_run.copy(), **self.flag.state()}
        if self.reacquire is not None:
            out.update(absent=self.absent.copy(), **self.reacquire.state())
        if self.limb_search is not None:
            out.update(self.limb_search.state())
        if self.budget is not None:
            out.update(self.budget.state())
        for pid, s, e in zip(self.ids, self.sets, self.estimates):
            for k, v in s.checkpoint().items():
                out[f"{pid}/{k}"] = v
            out[f"{pid}/estimate"] = e
        return out

    def restore(self, state: dict[str, np.ndarray], rng_state: dict) -> None:
        self.lost = np.array(state["lost"], bool)
        self.lost_run = np.array(state["lost_run"], np.int64)
        if not self.flag.restore(state):
            raise InputError("checkpoint: it has no state of the lost flag (written by an older stratapose); "
                             "track again with --force")
        self.sets = []
        for pid in self.ids:
            prefix = f"{pid}/"
            arrays = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
            self.sets.append(ParticleSet.from_checkpoint(arrays))
        self.estimates = [np.array(state[f"{pid}/estimate"], float) for pid in self.ids]
        self.absent = np.array(state.get("absent", np.zeros(len(self.ids), bool)), bool)
        if self.reacquire is not None:
            self.reacquire.restore(state)
        if self.limb_search is not None:
            self.limb_search.restore(state)
        if self.budget is not None:
            self.budget.restore(state)
        self.rng.bit_generator.state = rng_state

    # -- per frame ------------------------------------------------------------------------
    @property
    def backend(self):
        """The cue backend of the built-in cues (None when the config names none)."""
        for cue in self.cues:
            backend = getattr(cue, "backend", None)
            if backend is not None:
                return backend
        return None

    def _load(self, frame: int) -> tuple[int, list, list, dict[str, Any], dict[str, float]]:
        """Decode, segment and let every cue with a ``pack`` method pack the frame (runs in the
        background thread)."""
        t0 = time.perf_counter()
        images = self.reader.read(frame)
        t1 = time.perf_counter()
        sils = self.silhouettes.masks(frame, images)
        t2 = time.perf_counter()
        packed = {}
        for cue, rec in zip(self.cues, self.cue_records):
            pack = getattr(cue, "pack", None)
            if pack is not None:
                packed[rec.name] = self.calls.call("cues", rec.name, "pack", pack, images, sils)
        t3 = time.perf_counter()
        return frame, images, sils, packed, {"decode": t1 - t0, "segmentation": t2 - t1, "maps": t3 - t2}

    def _evaluate(self, params_list, layer: int) -> LayerFitness:
        """Log fitness (people, L, N) of one layer: every cue once, costs weighted by lambda,
        ``log f = -(beta C)^2``; a part on which every cue abstained gets log f = 0."""
        parts = tuple(self.layout.layers[layer])
        t0 = time.perf_counter()
        params = np.stack(params_list)
        params.setflags(write=False)

        def build(layer_only: int | None):
            def make() -> np.ndarray:
                return np.ascontiguousarray(np.stack([self.calls.call("body_models", b.name, "transforms", b.transforms,
                                                                      p, layer_only)
                                                      for b, p in zip(self.bodies, params_list)]), np.float32)
            return make

        batch = ParticleBatch(layer, parts, params, build=build(None), build_parts=build(layer), layout=self.layout)
        costs, abstains = {}, {}
        C = len(self.scene.rig)
        for cue, rec in zip(self.cues, self.cue_records):
            c0 = time.perf_counter()
            out = self.calls.call("cues", rec.name, f"evaluate (layer {layer})", cue.evaluate, batch)
            checked = check_cue_output(rec.name, out, batch, rec.per_camera, C)
            costs[rec.name] = part_costs(CueSums(checked.sums, checked.counts))
            if checked.abstain is not None:
                abstains[rec.name] = checked.abstain
            self.cue_timings[rec.name] += time.perf_counter() - c0
        abstained = None
        if abstains:
            total, none_left = weighted_cost_abstaining(costs, self.weights, abstains)
            abstained = none_left.all(axis=-1)  # (people, L): no cue for any particle
        else:
            total = total_cost(costs, self.weights)  # C = sum of lambda * cost, in the config's cue order
        beta = self.beta[list(parts)]
        self.timings["kernels"] += time.perf_counter() - t0
        log_f = -np.square(beta[None, :, None] * total)
        if abstains:
            log_f = np.where(none_left, 0.0, log_f)
        return LayerFitness(log_f, abstained)

    def _recovery_scales(self) -> list[np.ndarray]:
        """Per person (N, parts) dynamics multipliers: a part lost for ``lost_patience`` frames
        in a row has a random ``lost_fraction`` of its particles propagated with ``lost_widen``
        times the noise, so it can be found again while the rest keep tracking."""
        t = self.cfg["tracker"]
        n_parts = self.layout.n_parts
        out = []
        for p, s in enumerate(self.sets):
            scale = np.ones((s.n, n_parts))
            wide = self.lost_run[p] >= int(t["lost_patience"])
            if wide.any():
                pick = self.rng.random((s.n, n_parts)) < float(t["lost_fraction"])
                scale = np.where(pick & wide[None, :], float(t["lost_widen"]), 1.0)
            if np.any(np.asarray(self.noise_scale) != 1.0):
                scale = scale * np.asarray(self.noise_scale, float)
            out.append(scale)
        return out

    def propagate(self, person: int, layer: int, params: np.ndarray, state: dict[str, np.ndarray],
                  rng: np.random.Generator, scale: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                                        np.ndarray | None]:
        """The driver's proposal for one person and layer: the dynamics' propagation, the
        body model's constraint, the image proposals of a limb layer (when on) and the
        dynamics' state update, each checked. Returns ``(params, state, log importance
        weights (N, L) or None)``."""
        name, body = self.dynamics_name, self.bodies[person]
        shape = params.shape
        view = {k: _frozen(v) for k, v in state.items()}
        x, frozen = self._layer_move(person, layer, params, "propagate", view, rng, scale)
        log_w = None
        before = frozen
        if self.proposals is not None and layer > 0:
            parts = list(self.layout.layers[layer])
            flagged = self.flag.on if self.flag.needs_spread else self.lost  # the last frame's reported flag
            lost = flagged[person] if self.proposals.settings.trigger == "flagged" else self.lost[person]
            x, log_w, moved = self.proposals.propose(person, body, x, parts, lost, rng)
            x = self.calls.check_array("body_models", body.name, f"constrain (image proposals, layer {layer})", x,
                                       shape)
            if moved.any():  # the moved parts' velocities restart at zero
                before = params.copy()
                for k, part in enumerate(parts):
                    cols = list(self.layout.part_params(part))
                    rows = np.nonzero(moved[:, k])[0]
                    before[np.ix_(rows, cols)] = x[np.ix_(rows, cols)]
                before.setflags(write=False)
        new = self.calls.call("dynamics", name, f"update_state (layer {layer})", self.dynamics.update_state, layer,
                              before, x, view)
        want = {k for k, p in self.state_parts.items() if p in self.layout.layers[layer]}
        if not isinstance(new, dict) or set(new) != want:
            got = sorted(new) if isinstance(new, dict) else type(new).__name__
            raise PluginError(f"{self.calls.origin('dynamics', name)}: update_state (layer {layer}) must return the "
                              f"state of the layer's parts {sorted(want)}, got {got}")
        for k in want:
            new[k] = self.calls.check_array("dynamics", name, f"update_state (layer {layer}) {k!r}", new[k],
                                            (shape[0],) + self.state_shapes[k])
        return x, new, log_w

    def perturb(self, person: int, layer: int, params: np.ndarray, rng: np.random.Generator,
                scale: np.ndarray) -> np.ndarray:
        """The budget's move (:mod:`stratapose.tracking.budget`): the dynamics' noise alone on
        the layer's parts, then the body model's constraint, each checked. Returns (N, P)."""
        return self._layer_move(person, layer, params, "perturb", rng, scale)[0]

    def _layer_move(self, person: int, layer: int, params: np.ndarray, method: str, *args) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
        """The dynamics' ``method`` (``propagate`` or ``perturb``) on a read-only copy of
        ``params``, checked (shape, finite, nothing outside the layer moved), then the body
        model's constraint, checked. Returns ``(params (N, P), the read-only copy)``."""
        name, body = self.dynamics_name, self.bodies[person]
        shape = params.shape
        frozen = params.copy()
        frozen.setflags(write=False)
        what = f"{method} (layer {layer})"
        x = self.calls.call("dynamics", name, what, getattr(self.dynamics, method), layer, frozen, *args)
        x = self.calls.check_array("dynamics", name, what, x, shape)
        other = self._other_columns[layer]
        if other and not np.array_equal(x[:, other], params[:, other]):
            changed = np.nonzero((x[:, other] != params[:, other]).any(axis=0))[0]
            moved = [self.layout.param_names[other[i]] for i in changed]
            raise PluginError(f"{self.calls.origin('dynamics', name)}: {what} changed parameters outside the layer: "
                              f"{moved}")
        x = self.calls.call("body_models", body.name, f"constrain (layer {layer})", body.constrain, x, layer)
        return self.calls.check_array("body_models", body.name, f"constrain (layer {layer})", x, shape), frozen

    def track_frame(self, frame: int, images, sils, packed: dict[str, Any]) -> dict[str, dict[str, Any]]:
        """Track one frame (``packed``: what each cue's ``pack`` gave); returns the estimates
        per person id."""
        t0 = time.perf_counter()
        occ, occ_pack, body = self.occlusion_maps.maps(self.estimates, ~self.absent if self.absent.any() else None)
        self.timings["maps"] += time.perf_counter() - t0
        if self.device is not None:
            self.device.stage(sils)
        data = FrameData(frame, images, sils, occluders=occ, occluder_pack=occ_pack, body_maps=body, packed=packed,
                         device=self.device)
        self.calls.observe("stratapose_frame_start", frame=frame, data=data)
        for cue, rec in zip(self.cues, self.cue_records):
            c0 = time.perf_counter()
            self.calls.call("cues", rec.name, "prepare_frame", cue.prepare_frame, data)
            self.cue_timings[rec.name] += time.perf_counter() - c0
        if self.proposals is not None:
            self.proposals.prepare_frame(sils, [b.joints(e) for b, e in zip(self.bodies, self.estimates)])
        scales = self._recovery_scales()
        k0 = self.timings["kernels"]
        t1 = time.perf_counter()
        layout = self.layout
        budget = self.budget
        active = np.flatnonzero(~self.absent)
        if budget is not None:
            budget.begin_frame(active)
        if self.absent.any():  # the absent are not sampled (stratapose.tracking.subset)
            from stratapose.tracking.subset import sample_subset

            outcome = sample_subset(functools.partial(self._sample, budget=budget), self.sets, self._evaluate, self,
                                    active, self.estimates, scales)
        else:
            outcome = self._sample(self.sets, self._evaluate, self, scales, budget=budget)
        self.timings["sampling"] += (time.perf_counter() - t1) - (self.timings["kernels"] - k0)
        self.sets = outcome.sets
        lost_f = float(self.cfg["tracker"]["lost_fitness"])
        self.lost = outcome.confidence < lost_f
        self.lost_run = np.where(self.lost, self.lost_run + 1, 0)
        confidence = outcome.confidence
        if self.reacquire is not None:  # after sampling: search for the lost, look for the absent
            k0, t1 = self.timings["kernels"], time.perf_counter()
            confidence = self.reacquire.step(frame, images, sils, confidence)
            self.timings["reacquire"] += (time.perf_counter() - t1) - (self.timings["kernels"] - k0)
        if self.limb_search is not None:  # then the limbs lost for limb_search_patience frames
            k0, t1 = self.timings["kernels"], time.perf_counter()
            confidence = self.limb_search.step(frame, confidence)
            self.timings["reacquire"] += (time.perf_counter() - t1) - (self.timings["kernels"] - k0)
        if budget is not None:
            budget.update(confidence, ~self.absent)
        flagged = self.flag.update(confidence, self._spreads() if self.flag.needs_spread else None)
        result = {}
        self.estimates = []
        J = layout.n_joints
        for p, (pid, body, s) in enumerate(zip(self.ids, self.bodies, self.sets)):
            est = mean_pose(layout, s)
            est = self.calls.check_array("body_models", body.name, "constrain (estimate)",
                                         self.calls.call("body_models", body.name, "constrain (estimate)",
                                                         body.constrain, est[None], None)[0],
                                         (layout.n_params,))
            self.estimates.append(est)
            if self.absent[p]:
                result[pid] = {"absent": True}
                continue
            joints = self.calls.check_array("body_models", body.name, "joints",
                                            self.calls.call("body_models", body.name, "joints", body.joints, est), (J, 3))
            result[pid] = {
                "joints": joints,
                "params": est,
                "confidence": confidence[p],
                "lost": [layout.parts[k] for k in range(layout.n_parts) if flagged[p, k]],
            }
        self.calls.observe("stratapose_frame_end", frame=frame, estimates=result)
        return result

    def _sample(self, sets, evaluate, proposal, scales, rng: np.random.Generator | None = None, budget=None):
        """The fixed driver on ``sets`` with this run's layers, resampler and settings
        (:func:`stratapose.tracking.sampling.sample_frame`); ``rng`` defaults to the run's.
        ``budget``: the adaptive budget's passes (only the frame's own sampling has them)."""
        layout = self.layout
        return sample_frame(
            sets, evaluate, proposal, layout.layers, [layout.part_params(p) for p in range(layout.n_parts)],
            self.resampler, self.rng if rng is None else rng, compromise_mode=self.cfg["tracker"]["compromise"],
            scales=scales,
            state_parts=self.state_parts, weight_exponent=float(self.cfg["tracker"]["weight_exponent"]),
            budget=budget,
        )

    def _spreads(self) -> np.ndarray:
        """(people, parts) spread in mm of each part across its particles (the lost flag's
        second signal, :func:`stratapose.tracking.lost.spreads`)."""
        J = self.layout.n_joints

        def joints_of(p: int, params: np.ndarray) -> np.ndarray:
            body = self.bodies[p]
            out = self.calls.call("body_models", body.name, "joints (particles)", body.joints, params)
            return self.calls.check_array("body_models", body.name, "joints (particles)", out, (params.shape[0], J, 3))

        def frames_of(p: int, params: np.ndarray):
            body = self.bodies[p]
            return self.calls.call("body_models", body.name, "segment_frames (particles)", body.segment_frames, params)

        return spreads(self.layout, self.sets, joints_of, frames_of)

    def frames(self, frames: Iterable[int]) -> Iterator[tuple[int, dict[str, dict[str, Any]]]]:
        """Track ``frames`` in order, yielding ``(frame, estimates)`` after each (the time the
        caller spends between two items is booked as "output"). Decoding and segmentation run
        one frame ahead in a background thread."""
        frames = list(frames)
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
                yield f, estimates
                self.timings["output"] += time.perf_counter() - t0

    def run(self, frames: Iterable[int], emit: Callable[[int, dict], None]) -> int:
        """Track ``frames`` in order, calling ``emit(frame, estimates)`` after each; returns
        the number of frames tracked."""
        done = 0
        for f, estimates in self.frames(frames):
            emit(f, estimates)
            done += 1
        return done

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> Tracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the frame reader's files and the cue backend's device buffers."""
        close = getattr(self.reader, "close", None)
        if callable(close):
            close()
        self.cues = []
