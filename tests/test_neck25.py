"""The ``neck-25`` body model: layout, kinematics against direct formulas, shapes on the joints,
surfaces and rings, registration, and the synthetic studio's head."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stratapose.body import primitives, shapes
from stratapose.body.layout import JOINT_INDEX, PAPER22_LAYOUT, SEGMENTS
from stratapose.body.models.neck25 import HEAD_SEGMENT, Neck25, minimal_rotvec, neck25_layout
from stratapose.body.models.paper22 import Paper22
from stratapose.body.person import Person
from stratapose.errors import InputError
from stratapose.plugin.protocols import BodyModel
from stratapose.plugin.registry import load_registry

HEAD = JOINT_INDEX["head"]
THORAX = JOINT_INDEX["thorax"]


@pytest.fixture(scope="module")
def person() -> Person:
    return Person.from_height("alice", 1.72)


@pytest.fixture(scope="module")
def model(person) -> Neck25:
    return Neck25(person)


def reachable_poses(person: Person, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 22) paper-22 poses with random torso and reachable limb targets (an IK round trip)."""
    p22 = Paper22(person)
    x = np.zeros((n, 22))
    x[:, 0:3] = rng.normal([0.0, 0.0, 1.0], 0.3, (n, 3))
    x[:, 3:6] = rng.normal(0.0, 0.6, (n, 3))
    x[:, 6:22] = rng.normal(0.0, 0.3, (n, 16))
    return p22.params_from_joints(p22.joints(x))


def twist_free(rng: np.random.Generator, n: int, max_angle: float = 2.5) -> np.ndarray:
    """(n, 3) rotation vectors about axes perpendicular to +y (no twist about the neck)."""
    phi = rng.uniform(0, 2 * np.pi, n)
    axis = np.stack([np.cos(phi), np.zeros(n), np.sin(phi)], axis=1)
    return axis * rng.uniform(0.0, max_angle, n)[:, None]


# -- layout -------------------------------------------------------------------------------
@pytest.mark.parametrize("head_layer", ["limbs", "own"])
def test_layout_is_valid(head_layer):
    L = neck25_layout(head_layer)
    assert L.problems() == []
    assert L.n_params == 25 and L.param_names[:22] == PAPER22_LAYOUT.param_names
    assert L.parts == ("torso", "l_arm", "r_arm", "l_leg", "r_leg", "head")
    assert L.segments == SEGMENTS + ("head",) and L.segments.index("head") == HEAD_SEGMENT == 13
    assert L.segment_parent[13] == 0 and L.segment_part[13] == 5
    assert L.part_segments(0) == (0,) and L.part_segments(5) == (13,)
    (g,) = L.part_groups(5)
    assert g.kind == "rotation" and g.index == (22, 23, 24)
    assert L.layers[0] == (0,)
    want = ((0,), (1, 2, 3, 4, 5)) if head_layer == "limbs" else ((0,), (1, 2, 3, 4), (5,))
    assert L.layers == want
    assert L.joints == PAPER22_LAYOUT.joints


def test_settings_are_checked(person):
    assert Neck25(person, {"head_layer": "own"}).layout == neck25_layout("own")
    with pytest.raises(InputError, match="head_layer"):
        Neck25(person, {"head_layer": "neck"})
    with pytest.raises(InputError, match="unknown keys"):
        Neck25(person, {"head_rotation": 1})


def test_registered_and_follows_the_protocol(person):
    rec = load_registry().body_model("neck-25")
    body = rec.factory(person, {})
    assert isinstance(body, BodyModel) and body.name == "neck-25" and body.layout.name == "neck-25"


# -- kinematics ------------------------------------------------------------------------------
def test_zero_head_rotation_gives_paper22_joints_exactly(person, model):
    x22 = reachable_poses(person, np.random.default_rng(1), 50)
    x = np.concatenate([x22, np.zeros((50, 3))], axis=1)
    assert np.array_equal(model.joints(x), Paper22(person).joints(x22))


def test_head_joint_against_a_direct_formula(person, model):
    rng = np.random.default_rng(2)
    x = np.concatenate([reachable_poses(person, rng, 40), rng.normal(0, 1.0, (40, 3))], axis=1)
    J = model.joints(x)
    T, nh = person.lengths["torso"], person.lengths["neck_head"]
    Rt = Rotation.from_rotvec(x[:, 3:6]).as_matrix()
    Rh = Rotation.from_rotvec(x[:, 22:25]).as_matrix()
    thorax = x[:, 0:3] + Rt @ np.array([0.0, T / 2, 0.0])
    head = thorax + np.einsum("nij,nj->ni", Rt @ Rh, np.broadcast_to([0.0, nh, 0.0], (40, 3)))
    np.testing.assert_allclose(J[:, HEAD], head, atol=1e-12)
    np.testing.assert_allclose(J[:, THORAX], thorax, atol=1e-12)
    # every other joint is paper-22's
    others = [j for j in range(15) if j != HEAD]
    np.testing.assert_array_equal(J[:, others], Paper22(person).joints(x[:, :22])[:, others])


def test_minimal_rotation(person):
    rng = np.random.default_rng(3)
    d = rng.normal(size=(100, 3))
    r = minimal_rotvec(d)
    assert np.allclose(r[:, 1], 0.0)  # no twist: the axis is perpendicular to +y
    y = Rotation.from_rotvec(r).apply([0.0, 1.0, 0.0])
    np.testing.assert_allclose(y, d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(minimal_rotvec(np.array([[0.0, 2.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])),
                               [[0, 0, 0], [np.pi, 0, 0], [0, 0, 0]])


def test_params_from_joints_round_trip(person, model):
    rng = np.random.default_rng(4)
    x = np.concatenate([reachable_poses(person, rng, 60), twist_free(rng, 60)], axis=1)
    back = model.params_from_joints(model.joints(x))
    np.testing.assert_allclose(back[:, 22:25], x[:, 22:25], atol=1e-9)
    np.testing.assert_allclose(model.joints(back), model.joints(x), atol=1e-9)
    # a twist about the neck cannot be seen in the joints: the fit drops it, the head stays put
    x[:, 23] += 0.4
    np.testing.assert_allclose(model.joints(model.params_from_joints(model.joints(x))), model.joints(x), atol=1e-9)


def test_params_from_joints_of_a_bowed_head(person, model):
    """A measured head bowed 30 degrees forward about the thorax (an independent construction)."""
    x22 = np.zeros(22)
    x22[2] = 1.0  # torso frame = world axes: +y up the spine, +z forward
    J = Paper22(person).joints(x22)
    nh = person.lengths["neck_head"]
    a = np.radians(30.0)
    J[HEAD] = J[THORAX] + nh * np.array([0.0, np.cos(a), np.sin(a)])
    x = model.params_from_joints(J)
    assert np.degrees(np.linalg.norm(x[22:25])) == pytest.approx(30.0, abs=0.05)
    np.testing.assert_allclose(model.joints(x)[HEAD], J[HEAD], atol=1e-6)


# -- segments and shapes -----------------------------------------------------------------------
def test_head_segment_primitives_are_on_the_joints(person, model):
    rng = np.random.default_rng(6)
    x = np.concatenate([reachable_poses(person, rng, 20), twist_free(rng, 20, 1.0)], axis=1)
    J = model.joints(x)
    prims = model.shapes()
    assert len(prims) == 14 and len(prims[0]) == 3  # the torso keeps cylinder and caps
    neck, head = prims[HEAD_SEGMENT]
    assert isinstance(neck, primitives.Frustum) and neck.axis == 1 and isinstance(head, primitives.Ellipsoid)
    for R, t in (model.segment_frames(x), model.segment_frames_from_joints(J)):
        assert R.shape == (20, 14, 3, 3) and t.shape == (20, 14, 3)
        centre = np.einsum("nij,j->ni", R[:, 13], head.centre) + t[:, 13]
        np.testing.assert_allclose(centre, J[:, HEAD], atol=1e-9)
        base = np.einsum("nij,j->ni", R[:, 13], [0.0, neck.z0, 0.0]) + t[:, 13]
        np.testing.assert_allclose(base, J[:, THORAX], atol=1e-9)
        np.testing.assert_allclose(R[:, 13] @ np.array([0.0, 1.0, 0.0]),
                                   (J[:, HEAD] - J[:, THORAX]) / person.lengths["neck_head"], atol=1e-9)
    # the other 13 segments are paper-22's
    R, t = model.segment_frames(x)
    R22, t22 = Paper22(person).segment_frames(x[:, :22])
    np.testing.assert_array_equal(R[:, :13], R22)
    np.testing.assert_array_equal(t[:, :13], t22)


def test_zero_rotation_puts_the_neck_and_head_where_paper22_has_them(person, model):
    x = np.concatenate([reachable_poses(person, np.random.default_rng(7), 5), np.zeros((5, 3))], axis=1)
    R, t = model.segment_frames(x)
    R22, t22 = Paper22(person).segment_frames(x[:, :22])
    old = shapes.segment_shapes(person)[0][3:]  # paper-22's neck and head in the torso frame
    for new_p, old_p in zip(model.shapes()[HEAD_SEGMENT], old):
        lo, hi = new_p.bounds()
        lo0, hi0 = old_p.bounds()
        for a, b in ((lo, lo0), (hi, hi0)):
            np.testing.assert_allclose(np.einsum("nij,j->ni", R[:, 13], a) + t[:, 13],
                                       np.einsum("nij,j->ni", R22[:, 0], b) + t22[:, 0], atol=1e-12)


def test_transforms(person, model):
    rng = np.random.default_rng(8)
    x = np.concatenate([reachable_poses(person, rng, 10), twist_free(rng, 10)], axis=1)
    T = model.transforms(x)
    assert T.shape == (10, 14, 12) and T.dtype == np.float32 and T.flags.c_contiguous
    R, t = model.segment_frames(x)
    np.testing.assert_allclose(T[:, :, :9], R.reshape(10, 14, 9), atol=1e-6)
    np.testing.assert_allclose(T[:, :, 9:], t, atol=1e-6)
    T0 = model.transforms(x, 0)
    np.testing.assert_array_equal(T0[:, 0], T[:, 0])
    assert not T0[:, 1:].any()


def test_constrain_clamps_targets_keeps_the_head(person, model):
    x = np.zeros((3, 25))
    x[:, 6:9] = [5.0, 0.0, 0.0]  # far out of reach
    x[:, 22:25] = [0.3, 0.0, 0.1]
    out = model.constrain(x, 1)
    assert np.linalg.norm(out[:, 6:9], axis=1).max() < 1.0
    np.testing.assert_array_equal(out[:, 22:25], x[:, 22:25])
    np.testing.assert_array_equal(model.constrain(x, 0), x)
    own = Neck25(person, {"head_layer": "own"})
    np.testing.assert_array_equal(own.constrain(x, 2), x)


def test_surfaces_and_rings(person, model):
    surf = model.surface(256)
    assert len(surf) == 6 and all(len(s.points) == 256 for s in surf)
    assert set(surf[5].segment.tolist()) == {13} and set(surf[0].segment.tolist()) == {0}
    # the head's grid is on the neck and head: within their union's box, above the thorax
    neck, head = model.shapes()[HEAD_SEGMENT]
    assert surf[5].points[:, 1].min() >= -1e-9
    assert surf[5].points[:, 1].max() <= head.centre[1] + head.semi_axes[1] + 1e-9
    inside = [(head.implicit(p) < -1e-6) | (neck.implicit(p) < -1e-6) for p in surf[5].points]
    assert not any(inside)  # outer surface only
    rings = model.rings()
    assert len(rings) == 6 and set(rings[5][1].tolist()) == {13} and len(rings[5][0]) > 0
    assert model.ring_axis(13) == 1 and model.ring_axis(0) == 1 and model.ring_axis(3) == 2
    # the limbs' grids and rings are paper-22's
    p22 = Paper22(person)
    for k in range(1, 5):
        np.testing.assert_array_equal(surf[k].points, p22.surface(256)[k].points)
        np.testing.assert_array_equal(rings[k][0], p22.rings()[k][0])


# -- the synthetic studio ------------------------------------------------------------------------
def test_studio_draws_a_bowed_head_bowed(person):
    """The writer's frames put the rendered head where the head joint is."""
    from stratapose.synth.render import Body, Renderer, clothing_for
    from stratapose.synth.studio import camera_ring

    model = Neck25(person)
    J = Paper22(person).joints(np.r_[0.0, 0.0, 1.0, np.pi / 2, 0.0, 0.0, np.zeros(16)])  # torso up +z
    J = Paper22(person).joints(Paper22(person).params_from_joints(J))
    nh = person.lengths["neck_head"]
    bowed = J.copy()
    bowed[HEAD] = J[THORAX] + nh * np.array([0.0, 0.6, 0.8])  # 37 degrees towards +y
    cam = camera_ring(1, size=(160, 120))[0]
    out = []
    for joints in (J, bowed):
        R, t = model.segment_frames_from_joints(joints[None])
        body = Body(model.shapes(), R[0], t[0], clothing_for(0, np.random.default_rng(0)), 1,
                    0.5 * person.lengths["torso"])
        out.append(Renderer(cam).render([body], np.random.default_rng(0), noise=False).labels > 0)
    uv = cam.project(np.stack([J[HEAD], bowed[HEAD]]))
    for mask, (u, v) in zip(out, uv):
        assert mask[int(round(v)), int(round(u))]  # each head joint is on the drawn person
    assert (out[0] != out[1]).sum() > 10
