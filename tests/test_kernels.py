"""OpenCL cue kernels against the NumPy reference on the real body model.

Odd sizes on purpose: 97 particles (not a multiple of the local size), 5 cameras with one of
a different image size, 1 and 2 people. Outputs are pre-filled with NaN by both backends, so
an element a kernel does not write shows up as NaN.
"""

from __future__ import annotations

import numpy as np
import pytest

from stratapose.bench.fixtures import body_case
from stratapose.backends.reference.backend import NumpyBackend
from stratapose.errors import NoDeviceError

LAYERS = [(0,), (1, 2, 3, 4)]
CUES = ["overlap", "colour", "edge", "edge-dt"]


def _opencl(**kw):
    from stratapose.backends.opencl import OpenCLBackend

    try:
        return OpenCLBackend(**kw)
    except NoDeviceError as exc:  # pragma: no cover - machines without OpenCL; a build failure raises
        pytest.skip(f"no OpenCL device: {exc}")


@pytest.fixture(scope="module")
def cl_backend():
    return _opencl()


@pytest.fixture(scope="module", params=[1, 2], ids=["1person", "2people"])
def case(request):
    return body_case(request.param, cameras=5, particles=97, size=(241, 181),
                     rng=np.random.default_rng(10 + request.param))


@pytest.fixture(scope="module")
def results(case, cl_backend):
    nb = NumpyBackend()
    out = {}
    for b in (cl_backend, nb):
        b.set_scene(case.scene)
        b.set_frame(case.frame)
        out[b.name] = [b.evaluate(CUES, case.transforms, parts) for parts in LAYERS]
    return out


def test_every_output_written(results, case):
    P = case.transforms.shape[1]
    for name, layers in results.items():
        for parts, res in zip(LAYERS, layers):
            for cue, s in res.items():
                assert s.sum.shape == (len(case.persons), len(parts), P), (name, cue)
                assert np.isfinite(s.sum).all() and np.isfinite(s.count).all(), (name, cue, parts)


@pytest.mark.parametrize("cue", ["overlap", "colour"])
def test_overlap_colour_equal_exactly(results, cue):
    for a, b in zip(results["opencl"], results["numpy"]):
        np.testing.assert_array_equal(a[cue].count, b[cue].count)
        np.testing.assert_array_equal(a[cue].sum, b[cue].sum)
        assert a[cue].count.min() > 0  # every part is sampled: the comparison is not vacuous


@pytest.mark.parametrize("cue", ["edge", "edge-dt"])
def test_edge_equal_within_a_step(results, cue):
    for a, b in zip(results["opencl"], results["numpy"]):
        # the same contour points in every camera ...
        np.testing.assert_array_equal(a[cue].per_camera_count, b[cue].per_camera_count)
        assert a[cue].count.min() > 0
        # ... and the same distances: per item the totals differ only by float32 summation
        # order, far less than one search step (1 / 64 of t_max at the finest)
        diff = np.abs(a[cue].per_camera_sum.astype(np.float64) - b[cue].per_camera_sum)
        assert diff.max() <= 1e-5 * max(1.0, float(a[cue].per_camera_count.max()))


def test_costs_are_not_trivial(results):
    """Guard against a degenerate fixture: costs vary across particles and are in [0, 1]."""
    from stratapose.backends.costs import part_costs

    for res in results["opencl"]:
        for cue in CUES:
            c = part_costs(res[cue])
            assert (c >= 0).all() and (c <= 1).all()
            assert c.std() > 1e-3, cue


def test_fused_equals_separate_kernels(case, cl_backend):
    cl_backend.set_scene(case.scene)
    cl_backend.set_frame(case.frame)
    for parts in LAYERS:
        fused = cl_backend.evaluate(["overlap", "colour"], case.transforms, parts)
        o = cl_backend.evaluate(["overlap"], case.transforms, parts)["overlap"]
        c = cl_backend.evaluate(["colour"], case.transforms, parts)["colour"]
        np.testing.assert_array_equal(fused["overlap"].sum, o.sum)
        np.testing.assert_array_equal(fused["overlap"].count, o.count)
        np.testing.assert_array_equal(fused["colour"].sum, c.sum)
        np.testing.assert_array_equal(fused["colour"].count, c.count)


@pytest.mark.parametrize("local_size", [16, 64])
def test_local_size_does_not_change_results(case, results, local_size):
    b = _opencl(local_size=local_size)
    b.set_scene(case.scene)
    b.set_frame(case.frame)
    for parts, ref in zip(LAYERS, results["opencl"]):
        res = b.evaluate(CUES, case.transforms, parts)
        for cue in CUES:
            np.testing.assert_array_equal(res[cue].per_camera_sum if ref[cue].per_camera_sum is not None
                                          else res[cue].sum,
                                          ref[cue].per_camera_sum if ref[cue].per_camera_sum is not None
                                          else ref[cue].sum)


def test_layer_order_and_subsets(case, cl_backend):
    """Evaluating a part alone or in another order gives its row of the full layer."""
    cl_backend.set_scene(case.scene)
    cl_backend.set_frame(case.frame)
    full = cl_backend.evaluate(CUES, case.transforms, (1, 2, 3, 4))
    part = cl_backend.evaluate(CUES, case.transforms, (3, 1))
    for cue in CUES:
        np.testing.assert_array_equal(part[cue].sum[:, 0], full[cue].sum[:, 2])
        np.testing.assert_array_equal(part[cue].sum[:, 1], full[cue].sum[:, 0])


def _body_frame(case):
    """The case's frame with body maps of its true poses (and occluder maps for two people)."""
    import dataclasses

    from stratapose.body import kinematics
    from stratapose.body import shapes
    from stratapose.backends.depth import body_maps, occluder_maps

    parts = []
    for i, person in enumerate(case.persons):
        R, t = kinematics.segment_transforms(case.params[i][None], person)
        grid = shapes.surface_grid(person, 400)
        parts.append([np.einsum("mij,mj->mi", R[0][s.segment.astype(int)], s.points) + t[0][s.segment.astype(int)]
                      for s in grid])
    body = body_maps(case.rig, parts, 0.03)
    occ = None
    if len(parts) > 1:
        occ = np.empty((len(parts), body.shape[1]), np.float32)
        occluder_maps(case.rig, [np.concatenate(p) for p in parts], 0.03, out=occ)
    return dataclasses.replace(case.frame, body=body, occ=occ)


def test_body_maps_equal_and_skip_samples(case, cl_backend):
    """With body maps both backends agree, and colour and edge samples drop (none come back)."""
    frame = _body_frame(case)
    nb = NumpyBackend()
    out = {}
    for b in (cl_backend, nb):
        b.set_scene(case.scene)
        b.set_frame(frame)
        out[b.name] = [b.evaluate(CUES, case.transforms, parts) for parts in LAYERS]
    for a, b in zip(out["opencl"], out["numpy"]):
        for cue in ("overlap", "colour"):
            np.testing.assert_array_equal(a[cue].count, b[cue].count)
            np.testing.assert_array_equal(a[cue].sum, b[cue].sum)
        for cue in ("edge", "edge-dt"):
            np.testing.assert_array_equal(a[cue].per_camera_count, b[cue].per_camera_count)
            diff = np.abs(a[cue].per_camera_sum.astype(np.float64) - b[cue].per_camera_sum)
            assert diff.max() <= 1e-5 * max(1.0, float(a[cue].per_camera_count.max()))
    cl_backend.set_frame(case.frame)
    plain = [cl_backend.evaluate(CUES, case.transforms, parts) for parts in LAYERS]
    for a, p in zip(out["opencl"], plain):
        np.testing.assert_array_equal(a["overlap"].count, p["overlap"].count)  # overlap ignores the maps
        for cue in ("colour", "edge", "edge-dt"):
            assert (a[cue].count <= p[cue].count).all(), cue
    # the arms and legs are hidden by the torso or each other somewhere in some view
    for cue in ("colour", "edge", "edge-dt"):
        assert out["opencl"][1][cue].count.sum() < 0.97 * plain[1][cue].count.sum(), cue
