"""Per-frame packing: bit-packed silhouettes, packed HSV, boundary distances (independent checks)."""

from __future__ import annotations

import colorsys

import numpy as np

from stratapose.backends.frame import boundary_distance, pack_bgr, pack_bits, pack_hsv, unpack_hsv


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
