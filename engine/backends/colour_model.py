"""The colour model of a person (paper section 3.1; method notes, Colour model).

For every point of each part's surface grid, posed at one frame with known poses: in every
camera where the point faces the camera and is not hidden (by another part or another
person: a z-buffer of all posed bodies), the HSV of a 3x3 pixel window is sampled; the model
colour is the mean over all window pixels of all such views (hue averaged on the circle,
weighted by saturation, since the hue of a grey pixel is noise), and points whose colour
varies too much get none (NaN). HSV as :func:`stratapose.backends.packing.frame.hsv_float`: hue in
degrees [0, 360), s and v in [0, 1].

File ``people/<id>.colour.npz`` (conventions): ``format_version`` and per part
``<part>_segment`` (M,) int8, ``<part>_points`` (M, 3) float32 (segment frame),
``<part>_hsv`` (M, 3) float32 (NaN where no colour). Readers match by points, not by index.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stratapose.backends.packing.frame import hsv_float
from stratapose.errors import InputError
from stratapose.body.layout import PARTS

FORMAT_VERSION = 1
#: Default variance threshold: mean squared distance of the window pixels from their mean in
#: the HSV cone (s cos h, s sin h, v); 0.02 is a standard deviation of about 0.14 (on the synth
#: studio 0.01 left most shirt points without colour: lighting differs between views).
MAX_VARIANCE = 0.02


@dataclass(frozen=True)
class ColourModel:
    """Per part (in the body model's part order): segment (M,) int8, points (M, 3) float32,
    hsv (M, 3) float32."""

    segment: tuple[np.ndarray, ...]
    points: tuple[np.ndarray, ...]
    hsv: tuple[np.ndarray, ...]

    def save(self, path: str | Path, parts: Sequence[str] = PARTS) -> Path:
        """Write ``people/<id>.colour.npz`` (``parts``: the body model's part names)."""
        path = Path(path)
        if len(parts) != len(self.segment):
            raise ValueError(f"colour model: {len(self.segment)} parts, {len(parts)} names")
        arrays: dict[str, np.ndarray] = {"format_version": np.array(FORMAT_VERSION)}
        for k, name in enumerate(parts):
            arrays[f"{name}_segment"] = np.asarray(self.segment[k], np.int8)
            arrays[f"{name}_points"] = np.asarray(self.points[k], np.float32)
            arrays[f"{name}_hsv"] = np.asarray(self.hsv[k], np.float32)
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path, parts: Sequence[str] = PARTS) -> ColourModel:
        """Read a colour model file for a body model with ``parts``; every problem is an
        :class:`InputError` naming the file."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}  # read everything now: a corrupt member fails here
        except Exception as exc:  # zip, zlib, pickle and OS errors of a damaged file
            raise InputError(f"{path}: cannot read a colour model ({type(exc).__name__}: {exc}); rebuild it with "
                             f"`stratapose track --save-colour` or `stratapose model`, or delete it") from None
        keys = set(data)
        want = {"format_version"} | {f"{p}_{k}" for p in parts for k in ("segment", "points", "hsv")}
        problems = [f"{path}: missing key {k!r}" for k in sorted(want - keys)]
        problems += [f"{path}: unknown key {k!r}" for k in sorted(keys - want)]
        if problems:
            raise InputError("\n".join(problems))
        if int(data["format_version"]) != FORMAT_VERSION:
            raise InputError(f"{path}: format_version {int(data['format_version'])}, expected {FORMAT_VERSION}")
        seg, pts, hsv = [], [], []
        for p in parts:
            s, x, c = data[f"{p}_segment"], data[f"{p}_points"], data[f"{p}_hsv"]
            M = len(s)
            if s.shape != (M,) or x.shape != (M, 3) or c.shape != (M, 3):
                raise InputError(f"{path}: part {p!r}: expected segment (M,), points (M, 3), hsv (M, 3), "
                                 f"got {s.shape}, {x.shape}, {c.shape}")
            if s.dtype != np.int8 or x.dtype != np.float32 or c.dtype != np.float32:
                raise InputError(f"{path}: part {p!r}: expected int8 segment and float32 points and hsv, "
                                 f"got {s.dtype}, {x.dtype}, {c.dtype}")
            ok = np.all(np.isfinite(c), axis=1)
            if np.any((c[ok, 0] < 0) | (c[ok, 0] >= 360) | (c[ok, 1:] < 0).any(1) | (c[ok, 1:] > 1).any(1)):
                raise InputError(f"{path}: part {p!r}: hue must be in [0, 360) degrees, s and v in [0, 1]")
            seg.append(s), pts.append(x), hsv.append(c)
        return cls(tuple(seg), tuple(pts), tuple(hsv))

    def on_grid(self, surfaces: Sequence[object], tol: float = 1e-4) -> list[np.ndarray]:
        """Model colours of another grid's points, matched by segment and position.

        Parameters
        ----------
        surfaces
            One ``PartSurface`` per part (points (M, 3), segment (M,)).
        tol
            A grid point takes the colour of a model point of the same segment within ``tol``
            metres; otherwise it has none.

        Returns
        -------
        list of (M, 3) float64 arrays, one per part, NaN rows where no colour.
        """
        out = []
        for k, surf in enumerate(surfaces):
            gp = np.asarray(surf.points, np.float64)
            gs = np.asarray(surf.segment)
            res = np.full((len(gp), 3), np.nan)
            mp = np.asarray(self.points[k], np.float64)
            ms = np.asarray(self.segment[k])
            for s in np.unique(gs):  # per segment, vectorised over points
                gi, mi = np.nonzero(gs == s)[0], np.nonzero(ms == s)[0]
                if not len(mi):
                    continue
                d2 = ((gp[gi, None, :] - mp[None, mi, :]) ** 2).sum(-1)
                j = np.argmin(d2, axis=1)
                hit = d2[np.arange(len(gi)), j] <= tol * tol
                res[gi[hit]] = self.hsv[k][mi[j[hit]]]
            out.append(res)
        return out


def _window_samples(hsv: np.ndarray, cu: np.ndarray, cv: np.ndarray, half: int) -> np.ndarray:
    """HSV of the (2 half + 1)^2 window around pixels (cu, cv): (M, n, 3)."""
    d = np.arange(-half, half + 1)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    return hsv[cv[:, None] + dy.ravel()[None], cu[:, None] + dx.ravel()[None]]


def build_colour_model(rig, images: Sequence[np.ndarray], surfaces: Sequence[object], R: np.ndarray,
                       t: np.ndarray, zbuffers: Sequence[np.ndarray] | None = None, window: int = 3,
                       max_variance: float = MAX_VARIANCE, visibility_tol: float = 0.03) -> ColourModel:
    """Build one person's colour model from one frame.

    Parameters
    ----------
    rig
        Cameras (``stratapose.cameras.rig.CameraRig``).
    images
        Per camera (h, w, 3) uint8 BGR at the frame.
    surfaces
        The person's ``PartSurface`` grids, one per part (segment coordinates).
    R : (S, 3, 3), t : (S, 3)
        The person's segment transforms at the frame.
    zbuffers
        Per camera (h, w) depth of all posed bodies (every person), e.g. from
        :func:`stratapose.backends.depth.splat_depth`; a point deeper than it by more than
        ``visibility_tol`` is hidden there. None: no hiding test.
    window
        Odd window size in pixels (3).
    max_variance
        Points whose samples vary more than this (see :data:`MAX_VARIANCE`) get no colour.
    """
    cams = list(rig)
    if len(images) != len(cams):
        raise InputError(f"colour model: expected {len(cams)} images, got {len(images)}")
    if window < 1 or window % 2 == 0:
        raise InputError(f"colour model: window must be an odd number of pixels, got {window}")
    half = window // 2
    hsvs = []
    for c, (cam, im) in enumerate(zip(cams, images)):
        w, h = cam.size
        if im.shape != (h, w, 3) or im.dtype != np.uint8:
            raise InputError(f"colour model: image of camera {cam.name!r}: expected ({h}, {w}, 3) uint8, "
                             f"got {im.shape} {im.dtype}")
        hsvs.append(hsv_float(im).astype(np.float64))
    seg_out, pts_out, hsv_out = [], [], []
    for surf in surfaces:
        g = np.asarray(surf.segment).astype(np.int64)
        p = np.asarray(surf.points, np.float64)
        X = np.einsum("mij,mj->mi", R[g], p) + t[g]
        N = np.einsum("mij,mj->mi", R[g], np.asarray(surf.normals, np.float64))
        samples, masks = [], []
        for c, cam in enumerate(cams):
            w, h = cam.size
            z = cam.depth(X)
            uv = cam.project(X)
            cu = np.floor(uv[:, 0] + 0.5)
            cv = np.floor(uv[:, 1] + 0.5)
            ok = ((z > 0) & (np.einsum("mi,mi->m", N, X - cam.centre) < 0)
                  & (cu >= half) & (cu < w - half) & (cv >= half) & (cv < h - half))
            cu = np.where(ok, cu, half).astype(np.int64)
            cv = np.where(ok, cv, half).astype(np.int64)
            if zbuffers is not None:
                ok &= z <= zbuffers[c][cv, cu] + visibility_tol
            samples.append(_window_samples(hsvs[c], cu, cv, half))
            masks.append(np.repeat(ok[:, None], window * window, axis=1))
        S = np.concatenate(samples, axis=1)  # (M, n, 3)
        W = np.concatenate(masks, axis=1).astype(np.float64)  # (M, n)
        hsv_out.append(_mean_colour(S, W, max_variance))
        seg_out.append(np.asarray(surf.segment, np.int8))
        pts_out.append(p.astype(np.float32))
    return ColourModel(tuple(seg_out), tuple(pts_out), tuple(hsv_out))


def _mean_colour(S: np.ndarray, W: np.ndarray, max_variance: float) -> np.ndarray:
    """Masked mean colour per point, NaN where no sample or too much variance: (M, 3) float32."""
    n = W.sum(1)
    ang = np.radians(S[..., 0])
    s, v = S[..., 1], S[..., 2]
    cone = np.stack([s * np.cos(ang), s * np.sin(ang), v], -1)  # (M, n, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_cone = (cone * W[..., None]).sum(1) / n[:, None]
        var = (((cone - mean_cone[:, None, :]) ** 2).sum(-1) * W).sum(1) / n
        ms = (s * W).sum(1) / n
        mv = (v * W).sum(1) / n
        hue = np.degrees(np.arctan2((np.sin(ang) * s * W).sum(1), (np.cos(ang) * s * W).sum(1))) % 360.0
    out = np.stack([hue, ms, mv], -1)
    out[(n == 0) | ~(var <= max_variance)] = np.nan
    out[:, 0] = np.where(out[:, 0] >= 360.0, 0.0, out[:, 0])
    return out.astype(np.float32)


def grid_spacing(points: np.ndarray) -> float:
    """Median nearest-neighbour distance of a point set (N, 3), from every 16th point.

    The squared distances are summed per coordinate, ``dx^2 + dy^2 + dz^2`` in that order
    (the same floats as summing the last axis of the (probe, N, 3) differences), 64 probe
    points at a time so that the work stays in the cache.
    """
    points = np.asarray(points)
    probe = points[::16]
    cols = [np.ascontiguousarray(points[:, k]) for k in range(3)]
    near = np.empty(len(probe), dtype=np.result_type(points, np.float16))
    for i in range(0, len(probe), 64):
        p = probe[i:i + 64]
        d = p[:, 0, None] - cols[0]
        d2 = d * d
        for k in (1, 2):
            d = p[:, k, None] - cols[k]
            d2 += d * d
        d2[d2 == 0] = np.inf
        near[i:i + 64] = d2.min(1)
    return float(np.sqrt(np.median(near)))


def build_colour_models(rig, images: Sequence[np.ndarray], bodies: Sequence[object],
                        poses: Sequence[tuple[np.ndarray, np.ndarray]], points_per_part: int | None = None,
                        dense_points: int = 4000, **kwargs) -> list[ColourModel]:
    """Colour models of every person at one frame, with a z-buffer of all posed bodies.

    Parameters
    ----------
    bodies
        Each person's body model (``BodyModel.surface`` gives the grids).
    poses
        Per person (R (S, 3, 3), t (S, 3)) at the frame (S segments).
    points_per_part
        Grid size (default the body model's).
    dense_points
        Points per part of the dense grids splatted into the z-buffer.
    """
    from stratapose.backends.depth import splat_depth

    cams = list(rig)
    world, spacing = [], []
    for body, (R, t) in zip(bodies, poses):
        for surf in body.surface(dense_points):
            g = surf.segment.astype(np.int64)
            world.append(np.einsum("mij,mj->mi", R[g], surf.points) + t[g])
            spacing.append(grid_spacing(world[-1]))
    allp = np.concatenate(world)
    zb = [splat_depth(cam, allp, max(spacing)) for cam in cams]
    out = []
    for body, (R, t) in zip(bodies, poses):
        grid = body.surface(points_per_part)
        out.append(build_colour_model(rig, images, grid, R, t, zb, **kwargs))
    return out
