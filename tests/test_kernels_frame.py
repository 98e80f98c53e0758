"""Per-frame packing: bit-packed silhouettes, packed HSV, boundary distances (independent checks)."""

from __future__ import annotations

import colorsys

import numpy as np

from stratapose.backends.packing.frame import boundary_distance, pack_bgr, pack_bits, pack_hsv, unpack_hsv


def test_bits_match_the_pixels():
    rng = np.random.default_rng(0)
    sil = (rng.random((7, 45)) < 0.5).astype(np.uint8)
    words = pack_bits(sil)
    assert words.shape == (7, 2) and words.dtype == np.uint32
    y, x = np.nonzero(np.ones_like(sil))
    got = (words[y, x >> 5] >> (x & 31).astype(np.uint32)) & 1
    np.testing.assert_array_equal(got, sil[y, x])


def test_packed_hsv_matches_colorsys():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (9, 13, 3), dtype=np.uint8)
    sil = (rng.random((9, 13)) < 0.5).astype(np.uint8)
    pix = pack_bgr(img, sil)
    h, s, v = unpack_hsv(pix)
    np.testing.assert_array_equal(pix >> 31, sil)
    for (yy, xx) in np.ndindex(9, 13):
        b, g, r = img[yy, xx] / 255.0
        hh, ss, vv = colorsys.rgb_to_hsv(r, g, b)
        dh = abs((h[yy, xx] - 360 * hh + 180) % 360 - 180)
        if ss > 0.05:  # hue of near-grey pixels is ill-conditioned
            assert dh <= 360 / 256 + 1e-3
        assert abs(s[yy, xx] - ss) <= 1 / 255 + 1e-6
        assert abs(v[yy, xx] - vv) <= 1 / 255 + 1e-6
    # the float path quantises the same way
    hsv = np.stack([h, s, v], -1)
    np.testing.assert_array_equal(pack_hsv(hsv, sil), pix)


def test_boundary_distance_against_brute_force():
    sil = np.zeros((40, 50), np.uint8)
    sil[10:30, 12:35] = 1
    sil[18:22, 20:28] = 0
    d = boundary_distance(sil)
    yy, xx = np.mgrid[:40, :50]
    p = np.stack([yy.ravel(), xx.ravel()], 1).astype(float)
    lab = sil.ravel()
    brute = np.empty(len(p))
    for value in (0, 1):
        src, dst = lab == value, lab != value
        dist = np.sqrt(((p[src][:, None] - p[dst][None]) ** 2).sum(-1)).min(1)
        brute[src] = dist
    np.testing.assert_allclose(d.ravel(), brute - 0.5, atol=0.03 * brute.max(), rtol=0.03)
    assert boundary_distance(np.zeros((5, 6))).min() > 1e6  # empty silhouette: beyond any cap


def test_boundary_distance_far_from_the_silhouette_is_a_lower_bound():
    sil = np.zeros((300, 400), np.uint8)
    sil[140:160, 190:210] = 1
    d = boundary_distance(sil, margin=20)
    yy, xx = np.mgrid[:300, :400]
    dy = np.maximum(np.maximum(140 - yy, yy - 159), 0)
    dx = np.maximum(np.maximum(190 - xx, xx - 209), 0)
    true = np.sqrt(dx**2 + dy**2) - 0.5  # outside a rectangle, distance to its nearest pixel
    out = sil == 0
    assert (d[out] <= true[out] * 1.03 + 1e-3).all()  # never more than the truth (+ mask error)
    near = out & (true < 20)
    np.testing.assert_allclose(d[near], true[near], rtol=0.03, atol=0.03)
