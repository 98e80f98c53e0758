"""A third-party plugin package used by the tests (installed from a temporary folder).

- body model ``paper-18``: the paper's model without the four swivels (elbows and knees at
  swivel 0): 18 parameters, another layout than ``paper-22``;
- body model ``fat-22``: ``paper-22`` with every radius 40 % larger (a radii-only model);
- dynamics ``drift``: a Gaussian random walk of every parameter group plus a state of its
  own: a per-particle torso drift (3,) and a frame counter (), both owned by the root part.
"""

from __future__ import annotations

import numpy as np

from stratapose.body.layout import PAPER22_LAYOUT, BodyLayout, ParamGroup
from stratapose.body.models.paper22 import Paper22
from stratapose.geometry.rotation import matrix_to_rotvec, rotvec_to_matrix
from stratapose.plugin.hookspecs import hookimpl
from stratapose.plugin.protocols import StateSpec
from stratapose.plugin.records import BodyModelRecord, DynamicsRecord

SWIVELS = [9, 13, 17, 21]
KEEP = [i for i in range(22) if i not in SWIVELS]


def _layout18() -> BodyLayout:
    names = [PAPER22_LAYOUT.param_names[i] for i in KEEP]
    groups = [ParamGroup("torso.position", 0, "translation", (0, 1, 2)),
              ParamGroup("torso.rotation", 0, "rotation", (3, 4, 5))]
    for k, part in enumerate(("l_arm", "r_arm", "l_leg", "r_leg")):
        groups.append(ParamGroup(f"{part}.target", k + 1, "position", (6 + 3 * k, 7 + 3 * k, 8 + 3 * k)))
    L = PAPER22_LAYOUT
    return BodyLayout("paper-18", tuple(names), L.parts, tuple(groups), L.layers, L.segments, L.segment_part,
                      L.segment_parent)


class Paper18:
    """paper-22 with every swivel fixed at 0."""

    name = "paper-18"
    layout = _layout18()

    def __init__(self, person, settings=None):
        self.person = person
        self.inner = Paper22(person)

    def _to22(self, params):
        params = np.asarray(params, float)
        out = np.zeros(params.shape[:-1] + (22,))
        out[..., KEEP] = params
        return out

    def joints(self, params):
        return self.inner.joints(self._to22(params))

    def params_from_joints(self, joints):
        return self.inner.params_from_joints(joints)[..., KEEP]

    def constrain(self, params, layer):
        return self.inner.constrain(self._to22(params), layer)[..., KEEP]

    def segment_frames(self, params):
        return self.inner.segment_frames(self._to22(params))

    def transforms(self, params, layer=None):
        return self.inner.transforms(self._to22(params), layer)

    def segment_frames_from_joints(self, joints):
        return self.inner.segment_frames_from_joints(joints)

    def shapes(self):
        return self.inner.shapes()

    def surface(self, points_per_part=None):
        return self.inner.surface(points_per_part)

    def rings(self, spacing=0.02):
        return self.inner.rings(spacing)


class Fat22(Paper22):
    """paper-22 with every radius 40 % larger."""

    name = "fat-22"

    def __init__(self, person, settings=None):
        super().__init__(person.scaled(1.0, 1.4), settings)


class DriftDynamics:
    """Gaussian steps for every group; the torso centre also moves by a drift that is half the
    torso's last step (a state of its own), and a frame counter per particle."""

    name = "drift"

    def __init__(self, settings, context):
        self.layout = context.layout
        self.sd = float(settings.get("sd", 0.02))
        self.root = self.layout.parts[self.layout.layers[0][0]]

    def state_spec(self):
        return [StateSpec("drift", self.root, (3,)), StateSpec("frames", self.root, ())]

    def propagate(self, layer, params, state, rng, scale):
        out = params.copy()
        n = params.shape[0]
        for k, part in enumerate(self.layout.layers[layer]):
            s = self.sd * scale[:, k:k + 1]
            for g in self.layout.part_groups(part):
                idx = list(g.index)
                noise = rng.standard_normal((n, len(idx))) * s
                if g.kind == "rotation":
                    out[:, idx] = matrix_to_rotvec(rotvec_to_matrix(params[:, idx]) @ rotvec_to_matrix(noise))
                elif g.kind == "translation":
                    out[:, idx] += state["drift"] + noise
                else:
                    out[:, idx] += noise
        return out

    def update_state(self, layer, before, after, state):
        if layer != 0:
            return {}
        t = list(self.layout.groups[0].index)
        return {"drift": 0.5 * (after[:, t] - before[:, t]), "frames": state["frames"] + 1.0}


@hookimpl
def stratapose_register_body_models():
    return [BodyModelRecord(name="paper-18", factory=Paper18, description="paper-22 without swivels (test)"),
            BodyModelRecord(name="fat-22", factory=Fat22, description="paper-22, radii +40 % (test)")]


@hookimpl
def stratapose_register_dynamics():
    return [DynamicsRecord(name="drift", factory=DriftDynamics, description="random walk with a drift state (test)")]
