"""The costs mean something: on a chroma-keyed synthetic scene, the true pose scores strictly
better on every cue than +5 cm along each axis and +10 degrees about each axis that is not the
part's long axis, for every part (both backends)."""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.backends.costs import part_costs
from stratapose.backends.packing.frame import pack_frame
from stratapose.bench.fixtures import pack, rodrigues
from stratapose.backends.reference.backend import NumpyBackend
from stratapose.backends.packing.scene import build_scene_inputs
from stratapose.errors import NoDeviceError
from stratapose.body.layout import PART_SEGMENTS

CUES = ["overlap", "edge", "edge-dt", "colour"]


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    from stratapose.cli import main
    from stratapose.backends.colour_model import build_colour_models
    from stratapose.scene.reader import FrameReader
    from stratapose.body.kinematics import segment_transforms_from_joints
    from stratapose.scene.load import load_scene
    from stratapose.scene.segmentation.settings import SegmentationSettings
    from stratapose.scene.segmentation.silhouettes import segment

    out = tmp_path_factory.mktemp("synth") / "walk"
    assert main(["synth", str(out), "--people", "1", "--num-frames", "1", "--motion", "walk", "--seed", "4",
                 "--no-progress"]) == 0
    scene = load_scene(out)
    images = FrameReader(scene).read(scene.init_frame)
    sils = segment(images, scene.rig, SegmentationSettings(method="chroma"))  # keyed, not the label masks
    persons = [p.person for p in scene.people]
    joints = scene.init_joints()
    poses = [segment_transforms_from_joints(joints[i], p) for i, p in enumerate(persons)]
    from stratapose.body.models.paper22 import Paper22

    bodies = [Paper22(p) for p in persons]
    models = build_colour_models(scene.rig, images, bodies, poses)
    inputs = build_scene_inputs(scene.rig, bodies, models)
    frame = pack_frame(inputs.cameras, sils, images, distance=True)
    return inputs, frame, poses[0]


def _perturbations(R: np.ndarray, t: np.ndarray):
    """Particle 0 the true pose; then per part: +5 cm along world x, y, z and +10 degrees
    about the two axes perpendicular to the part's long axis (torso: its y; a limb: its upper
    bone's z), about the torso centre or the shoulder / hip. Returns transforms (1, P, 13, 12)
    and, per part, the particle indices of its perturbations."""
    Rs, ts, index = [R], [t], []
    for part, segs in enumerate(PART_SEGMENTS):
        segs = list(segs)
        mine = []
        for axis in range(3):
            R2, t2 = R.copy(), t.copy()
            t2[segs, axis] += 0.05
            mine.append(len(Rs))
            Rs.append(R2), ts.append(t2)
        base = segs[0]
        pivot = t[base]
        axes = [R[base][:, 0], R[base][:, 2]] if part == 0 else [R[base][:, 0], R[base][:, 1]]
        for ax in axes:
            Q = rodrigues(np.radians(10.0) * ax)
            R2, t2 = R.copy(), t.copy()
            R2[segs] = Q @ R[segs]
            t2[segs] = (t[segs] - pivot) @ Q.T + pivot
            mine.append(len(Rs))
            Rs.append(R2), ts.append(t2)
        index.append(mine)
    return pack(np.stack(Rs), np.stack(ts))[None], index


def _backends():
    from stratapose.backends.opencl import OpenCLBackend

    out = [NumpyBackend()]
    try:
        out.append(OpenCLBackend())
    except NoDeviceError:  # pragma: no cover - machines without OpenCL; a build failure raises
        pass
    return out


def test_true_pose_beats_every_perturbation(synth):
    inputs, frame, (R, t) = synth
    T, index = _perturbations(np.asarray(R, float), np.asarray(t, float))
    failures = []
    for b in _backends():
        b.set_scene(inputs)
        b.set_frame(frame)
        for layer in [(0,), (1, 2, 3, 4)]:
            res = b.evaluate(CUES, T, layer)
            for cue in CUES:
                cost = part_costs(res[cue])[0]
                for li, part in enumerate(layer):
                    truth, worse = cost[li, 0], cost[li, index[part]]
                    if not (worse > truth).all():
                        failures.append(f"{b.name} {cue} part {part}: true {truth:.3f}, perturbed {np.round(worse, 3)}")
    assert not failures, "\n".join(failures)
