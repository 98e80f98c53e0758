"""The plugin boundaries: a third-party body model with another parameter count, a dynamics
model with state of its own, a radii-only body model, and a PluginError naming the plugin
for everything a plugin can do wrong.

The third-party package (tests/plugin_packages/sp_thirdparty.py) is found through a
dist-info with an entry point in a temporary folder, as an installed distribution would be.
"""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import stratapose
from stratapose.cli import main
from stratapose.errors import InputError, PluginError
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.protocols import ABSTAIN, StateSpec
from stratapose.plugin.records import BodyModelRecord, CueRecord, DynamicsRecord
from stratapose.plugin.registry import load_registry

PACKAGES = Path(__file__).resolve().parent / "plugin_packages"
DIST = "sp-thirdparty"


@pytest.fixture
def thirdparty(tmp_path, monkeypatch, dist_info):
    site = tmp_path / "site"
    dist_info(site, DIST, "0.3", {"thirdparty": "sp_thirdparty"})
    monkeypatch.syspath_prepend(str(PACKAGES))
    monkeypatch.syspath_prepend(str(site))
    sys.modules.pop("sp_thirdparty", None)
    yield site
    sys.modules.pop("sp_thirdparty", None)


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("boundaries") / "s"
    assert main(["synth", str(folder), "--num-frames", "4", "--cameras", "3", "--size", "240x180",
                 "--no-progress"]) == 0
    return folder


def _config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "tracker.toml"
    path.write_text("[tracker]\nparticles = 30\n" + text)
    return path


def _lines(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]


# ----------------------------------------------------------------------------------------
# a body model with another parameter count and a dynamics model with state, end to end
# ----------------------------------------------------------------------------------------
def test_thirdparty_body_model_and_stateful_dynamics_track_from_cli_and_api(scene, thirdparty, tmp_path):
    cfg = _config(tmp_path, 'body_model = "paper-18"\ndynamics = "drift"\n[dynamics.drift]\nsd = 0.015\n')
    out = tmp_path / "out"
    assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--backend", "numpy",
                 "--no-progress"]) == 0
    lines = _lines(out)
    assert [ln["frame"] for ln in lines] == [0, 1, 2, 3]
    for ln in lines:
        person = ln["people"]["alice"]
        assert len(person["params"]) == 18 and len(person["joints"]) == 15
        assert list(person["confidence"]) == ["torso", "l_arm", "r_arm", "l_leg", "r_leg"]
    run = json.loads((out / "run.json").read_text())
    assert run["format_version"] == 2
    assert run["bodies"]["alice"]["body_model"] == "paper-18" and len(run["bodies"]["alice"]["params"]) == 18
    assert run["plugins"]["body_models"]["paper-18"] == {"distribution": DIST, "version": "0.3"}
    assert run["plugins"]["dynamics"]["drift"] == {"distribution": DIST, "version": "0.3"}
    # the dynamics' own state went through every resampling: every particle counted 4 frames
    with np.load(out / "checkpoint.npz") as z:
        np.testing.assert_array_equal(z["alice/state:frames"], np.full(30, 4.0))
        assert z["alice/state:drift"].shape == (30, 3) and np.any(z["alice/state:drift"] != 0)
    # the library API gives the same numbers (same seed, same backend)
    results = list(stratapose.track(scene, stratapose.load_config(cfg), seed=0, backend="numpy"))
    assert [r.frame for r in results] == [0, 1, 2, 3]
    for r, ln in zip(results, lines):
        assert r.people["alice"].params.tolist() == ln["people"]["alice"]["params"]
    # evaluate reads it (joints are the conventions' 15 whatever the model)
    assert main(["evaluate", str(out), str(scene), "--json"]) == 0


def test_resume_refuses_when_a_plugin_version_changed(scene, thirdparty, tmp_path):
    cfg = _config(tmp_path, 'dynamics = "drift"\n')
    out = tmp_path / "out"
    assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--backend", "numpy",
                 "--frames", "0:1", "--no-progress"]) == 0
    run = json.loads((out / "run.json").read_text())
    run["plugins"]["dynamics"]["drift"]["version"] = "0.2"
    (out / "run.json").write_text(json.dumps(run))
    assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--backend", "numpy",
                 "--frames", "0:1", "--resume", "--no-progress"]) == 2


def test_a_radii_only_body_model_changes_the_costs_and_the_output(scene, thirdparty, tmp_path):
    from stratapose.tracking.tracker import Tracker

    sc = stratapose.load_scene(scene)
    costs = {}
    for model in ("paper-22", "fat-22"):
        cfg = stratapose.load_config(overrides={"tracker": {"body_model": model, "particles": 20}})
        t = Tracker(sc, cfg, backend="numpy")
        t.setup()
        _, images, sils, packed, _ = t._load(0)
        t.cues[0].prepare_frame(stratapose.plugin.context.FrameData(0, images, sils, packed=packed))
        params = [np.repeat(t.init_params[0][None], 20, axis=0)]
        costs[model] = t._evaluate(params, 0).log_f
    assert not np.allclose(costs["paper-22"], costs["fat-22"])
    outs = {}
    for model in ("paper-22", "fat-22"):
        out = tmp_path / model
        cfg = _config(tmp_path, f'body_model = "{model}"\n')
        assert main(["track", str(scene), "-o", str(out), "--config", str(cfg), "--backend", "numpy",
                     "--no-progress"]) == 0
        outs[model] = (out / "poses.jsonl").read_bytes()
    assert outs["paper-22"] != outs["fat-22"]


# ----------------------------------------------------------------------------------------
# everything a plugin can do wrong names the plugin
# ----------------------------------------------------------------------------------------
def _plugin(**hooks) -> types.SimpleNamespace:
    return types.SimpleNamespace(**{k: hookimpl(v) for k, v in hooks.items()})


def _track(scene, registry, **overrides):
    cfg = stratapose.load_config(overrides={"tracker": {"particles": 12, **overrides}})
    return list(stratapose.track(scene, cfg, backend="numpy", frames=range(0, 2), registry=registry))


class GoodDynamics:
    name = "good"

    def __init__(self, settings, context):
        self.layout = context.layout

    def state_spec(self):
        return [StateSpec("k", "torso", (2,))]

    def propagate(self, layer, params, state, rng, scale):
        out = params.copy()
        cols = list(self.layout.layer_params(layer))
        out[:, cols] += 0.01 * rng.standard_normal((params.shape[0], len(cols)))
        return out

    def update_state(self, layer, before, after, state):
        return {"k": state["k"] + 1.0} if layer == 0 else {}


def _dynamics_registry(cls):
    def reg():
        return [DynamicsRecord(name="bad", factory=cls)]
    return load_registry(use_entry_points=False, extra_plugins=[("bad-plugin", _plugin(stratapose_register_dynamics=reg))])


@pytest.mark.parametrize("fault, message", [
    ("width", r"propagate \(layer 0\) returned shape \(12, 21\), expected \(12, 22\)"),
    ("nan", r"propagate \(layer 1\) returned non-finite values"),
    ("outside", r"propagate \(layer 0\) changed parameters outside the layer: \['l_arm.l_wrist.x'"),
    ("state", r"update_state \(layer 0\) must return the state of the layer's parts \['k'\], got \[\]"),
    ("state-shape", r"update_state \(layer 0\) 'k' returned shape \(12, 3\), expected \(12, 2\)"),
    ("raises", r"propagate \(layer 0\) failed: ZeroDivisionError"),
    ("factory", r"its factory failed: RuntimeError: no settings"),
])
def test_dynamics_faults_are_plugin_errors_naming_it(scene, fault, message):
    class Bad(GoodDynamics):
        def __init__(self, settings, context):
            if fault == "factory":
                raise RuntimeError("no settings")
            super().__init__(settings, context)

        def propagate(self, layer, params, state, rng, scale):
            out = super().propagate(layer, params, state, rng, scale)
            if fault == "width" and layer == 0:
                return out[:, :21]
            if fault == "nan" and layer == 1:
                out[0, 7] = np.nan
            if fault == "outside" and layer == 0:
                out[:, 6] += 1.0
            if fault == "raises":
                return 1 / 0
            return out

        def update_state(self, layer, before, after, state):
            if fault == "state":
                return {}
            if fault == "state-shape" and layer == 0:
                return {"k": np.zeros((before.shape[0], 3))}
            return super().update_state(layer, before, after, state)

    with pytest.raises(PluginError, match=r"dynamics model 'bad' \(distribution \(embedded\) embedded\): " + message):
        _track(scene, _dynamics_registry(Bad), dynamics="bad")


def test_the_budget_needs_the_dynamics_perturb_and_checks_it(scene):
    """A dynamics model without ``perturb`` runs as before, but ``[budget] passes`` with it is
    an input error naming the model; a perturb that moves another layer is a plugin error."""
    budget = {"passes": 1, "floor": 1.0}  # every part below the floor: a pass every frame

    def cfg():
        return stratapose.load_config(overrides={"tracker": {"particles": 12, "dynamics": "bad"}, "budget": budget})

    with pytest.raises(InputError, match=r"\[budget\] passes = 1: the dynamics 'bad' .* has no perturb method"):
        stratapose.Tracker(scene, cfg(), backend="numpy", registry=_dynamics_registry(GoodDynamics))

    class Perturbing(GoodDynamics):
        def perturb(self, layer, params, rng, scale):
            out = params.copy()
            out[:, 6] += 0.5 if layer == 0 else 0.0  # a limb moved in the torso's pass
            return out

    with pytest.raises(PluginError, match=r"dynamics model 'bad' .*: perturb \(layer 0\) changed parameters "
                                          r"outside the layer"):
        with stratapose.Tracker(scene, cfg(), backend="numpy", registry=_dynamics_registry(Perturbing)) as t:
            list(t.track(range(0, 2)))


def test_good_dynamics_state_is_carried(scene):
    with stratapose.Tracker(scene, stratapose.load_config(overrides={"tracker": {"particles": 12, "dynamics": "bad"}}),
                            backend="numpy", registry=_dynamics_registry(GoodDynamics)) as t:
        list(t.track(range(0, 3)))
        ck = t.checkpoint()
    np.testing.assert_array_equal(ck.state["alice/state:k"], np.full((12, 2), 3.0))


@pytest.mark.parametrize("fault, message", [
    ("factory", r"body model 'broken' \(distribution \(embedded\) embedded\): its factory failed: KeyError"),
    ("protocol", r"its factory returned a 'object', which lacks \['name', 'layout', 'person', 'joints'"),
    ("joints", r"body model 'broken' .*: joints returned shape \(14, 3\), expected \(15, 3\)"),
    ("init", r"params_from_joints returned shape \(21,\), expected \(22,\)"),
])
def test_body_model_faults_are_plugin_errors_naming_it(scene, fault, message):
    from stratapose.body.models.paper22 import Paper22

    class Broken(Paper22):
        name = "broken"

        def joints(self, params):
            j = super().joints(params)
            return j[:14] if fault == "joints" else j

        def params_from_joints(self, joints):
            p = super().params_from_joints(joints)
            return p[:21] if fault == "init" else p

    def factory(person, settings):
        if fault == "factory":
            raise KeyError("radius")
        if fault == "protocol":
            return object()
        return Broken(person, settings)

    reg = load_registry(use_entry_points=False, extra_plugins=[("bm", _plugin(
        stratapose_register_body_models=lambda: [BodyModelRecord(name="broken", factory=factory)]))])
    with pytest.raises(PluginError, match=message):
        _track(scene, reg, body_model="broken")


class ProbeCue:
    def __init__(self, context, settings, fault=None):
        self.fault = fault
        self.n_cams = len(context.rig)

    def prepare_frame(self, data):
        if self.fault == "prepare":
            raise ValueError("no frame for me")

    def evaluate(self, batch):
        people, n = batch.params.shape[:2]
        L = len(batch.parts)
        sums = np.full((people, n, L), 1.0, np.float32)
        counts = np.full((people, n, L), 4.0, np.float32)
        if self.fault == "abstain":
            for j, part in enumerate(batch.parts):
                if batch.layout.parts[part] == "l_arm":
                    counts[:, :, j] = ABSTAIN
        return sums, counts


def _cue_registry(fault):
    rec = CueRecord(name="probe", factory=lambda c, s: ProbeCue(c, s, fault))
    return load_registry(use_entry_points=False, extra_plugins=[("probe-plugin", _plugin(
        stratapose_register_cues=lambda: [rec]))])


def test_a_failing_prepare_frame_names_the_cue(scene):
    with pytest.raises(PluginError, match=r"cue 'probe' \(distribution \(embedded\) embedded\): prepare_frame "
                                          r"failed: ValueError: no frame for me"):
        _track(scene, _cue_registry("prepare"), cues=["overlap", "probe"])


def test_a_part_on_which_every_cue_abstains_is_flagged_lost_and_follows_its_dynamics(scene):
    results = _track(scene, _cue_registry("abstain"), cues=["probe"])
    for r in results:
        person = r.people["alice"]
        assert person.confidence["l_arm"] == 0.0 and "l_arm" in person.lost
        assert person.confidence["torso"] > 0 and "torso" not in person.lost


def test_abstaining_cues_leave_the_scale_of_the_cost():
    from stratapose.backends.costs import weighted_cost_abstaining

    rng = np.random.default_rng(0)
    a, b = rng.random((1, 2, 5)), rng.random((1, 2, 5))
    ab = np.zeros((1, 2, 5), bool)
    ab[0, 1, :3] = True  # cue "b" abstains on part 1 for three particles
    total, none_left = weighted_cost_abstaining({"a": a, "b": b}, {"a": 0.5, "b": 1.5}, {"b": ab})
    want = 0.5 * a + 1.5 * b
    want[0, 1, :3] = 0.5 * a[0, 1, :3] * (2.0 / 0.5)
    np.testing.assert_allclose(total, want)
    assert not none_left.any()


def test_a_failing_observer_is_named_and_observers_cannot_change_the_output(scene, tmp_path):
    plain = _track(scene, load_registry(use_entry_points=False))

    def end(frame, estimates):
        estimates["alice"]["params"][0] += 1.0

    reg = load_registry(use_entry_points=False, extra_plugins=[("meddler", _plugin(stratapose_frame_end=end))])
    with pytest.raises(PluginError, match=r"plugin 'meddler' .*: stratapose_frame_end failed: ValueError: "
                                          r"assignment destination is read-only"):
        _track(scene, reg)
    seen = []

    def look(frame, estimates):
        seen.append((frame, estimates["alice"]["params"].copy()))

    reg = load_registry(use_entry_points=False, extra_plugins=[("watcher", _plugin(stratapose_frame_end=look))])
    watched = _track(scene, reg)
    assert [f for f, _ in seen] == [0, 1]
    for a, b, (_, p) in zip(plain, watched, seen):
        assert a.people["alice"].params.tolist() == b.people["alice"].params.tolist() == p.tolist()


def test_a_record_for_a_newer_plugin_api_is_refused():
    with pytest.raises(PluginError, match=rf"written for plugin API {stratapose.PLUGIN_API + 1}; this stratapose "
                                          rf"has plugin API {stratapose.PLUGIN_API}"):
        CueRecord(name="future", factory=ProbeCue, api=stratapose.PLUGIN_API + 1)
    reg = load_registry(use_entry_points=False, extra_plugins=[("future", _plugin(
        stratapose_register_cues=lambda: [CueRecord(name="future", factory=ProbeCue, api=99)]))])
    assert "future" not in reg.kinds["cues"]
    assert any("plugin API 99" in msg for msg in reg.broken)


# ----------------------------------------------------------------------------------------
# the plugin guide's dynamics and body-model examples run as written
# ----------------------------------------------------------------------------------------
def _guide_block(heading: str) -> types.ModuleType:
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "plugins.md").read_text()
    section = text[text.index(heading):]
    section = section[:section.index("\n## ", 3)]
    code = re.findall(r"```python\n(.*?)```", section, re.S)[-1]
    module = types.ModuleType(heading.split()[-2])
    exec(compile(code, f"docs/plugins.md ({heading})", "exec"), module.__dict__)
    return module


def test_the_guides_dynamics_and_body_model_examples_track(scene):
    dyn = _guide_block("## A dynamics plugin")
    body = _guide_block("## A body model plugin")
    reg = load_registry(use_entry_points=False, extra_plugins=[("guide-dynamics", dyn), ("guide-body", body)])
    cfg = stratapose.load_config(overrides={"tracker": {"particles": 12, "dynamics": "random-walk",
                                                        "body_model": "slim-22"},
                                            "dynamics": {"random-walk": {"sd": 0.01}}})
    with stratapose.Tracker(scene, cfg, backend="numpy", registry=reg) as t:
        results = list(t.track(range(0, 3)))
        ck = t.checkpoint()
        assert t.bodies[0].person.radii["thigh"][0] == pytest.approx(0.9 * stratapose.load_scene(scene).people[0]
                                                                     .person.radii["thigh"][0])
    assert [r.frame for r in results] == [0, 1, 2]
    assert ck.state["alice/state:drift"].shape == (12, 3) and np.any(ck.state["alice/state:drift"] != 0)


@pytest.mark.parametrize("fault, message", [
    ("evaluate", r"cue 'probe' .*: evaluate \(layer 0\) failed: KeyError"),
    ("pack", r"cue 'probe' .*: pack failed: MemoryError"),
])
def test_a_failing_evaluate_or_pack_names_the_cue(scene, fault, message):
    class Bad(ProbeCue):
        def pack(self, images, silhouettes):
            if fault == "pack":
                raise MemoryError("no room")
            return None

        def evaluate(self, batch):
            if fault == "evaluate":
                raise KeyError("l_arm")
            return super().evaluate(batch)

    reg = load_registry(use_entry_points=False, extra_plugins=[("bad-cue", _plugin(
        stratapose_register_cues=lambda: [CueRecord(name="probe", factory=lambda c, s: Bad(c, s))]))])
    with pytest.raises(PluginError, match=message):
        _track(scene, reg, cues=["overlap", "probe"])


def test_the_01_import_paths_still_work_with_a_deprecation_warning():
    import importlib

    for old, new in (("stratapose.hookspecs", "stratapose.plugin.hookspecs"),
                     ("stratapose.records", "stratapose.plugin.records"),
                     ("stratapose.cue_protocol", "stratapose.plugin.context")):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: import from {new}"):
            module = importlib.import_module(old)
        new_module = importlib.import_module(new)
        for name in new_module.__all__:
            assert getattr(module, name) is getattr(new_module, name)
    from stratapose.body.models.paper22 import Paper22
    from stratapose.plugins.body_models import Paper22 as Old

    assert Old is Paper22
