"""Colour signatures for matching the visual hull's blobs to people (``stratapose init``).

When a person has a colour model (``people/<id>.colour.npz``, written by ``stratapose
model`` or by the first tracked take), ``init`` compares its clothes with each blob's:

- A person's signature is two colours: the mean of its colour model's ``torso`` points and
  the mean of its leg parts' points (``l_leg``, ``r_leg``).
- A blob's signature is the same two colours sampled from the images: the hull cells of the
  blob in a torso band (55-75 % of the blob's height) and a leg band (15-40 %), each cell
  projected into every camera where it falls inside the silhouette; the mean per camera,
  then the median over cameras (a view where another person hides the cells is outvoted).
- Colours are averaged in the HSV cone, (s cos h, s sin h, v) with s and v in [0, 1], so
  grey pixels' noisy hue counts for little; the distance of two signatures is the mean of
  their two colours' Euclidean distances (0 to about 1.4).

:func:`stratapose.tracking.init_search.match_blobs` adds ``weight`` times this distance
(metres per unit; 1 by default) to the height difference of every pairing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stratapose.tracking.hull import Blob, Hull

__all__ = ["BANDS", "cone", "person_signature", "load_signature", "blob_signatures", "colour_costs",
           "blob_colour_costs"]

#: (lower, upper) fractions of a blob's height: the torso band and the leg band.
BANDS = ((0.55, 0.75), (0.15, 0.40))
#: floor distance (metres) from a blob's centre within which its hull cells are sampled.
RADIUS = 0.35


def cone(hsv: np.ndarray) -> np.ndarray:
    """HSV (..., 3) (hue degrees, s, v in [0, 1]) -> the cone's (s cos h, s sin h, v) (..., 3)."""
    hsv = np.asarray(hsv, float)
    h = np.deg2rad(hsv[..., 0])
    return np.stack([hsv[..., 1] * np.cos(h), hsv[..., 1] * np.sin(h), hsv[..., 2]], axis=-1)


def person_signature(model, parts: Sequence[str]) -> np.ndarray:
    """(2, 3) cone colours of a colour model (``parts``: the body model's part names): the torso
    and the legs; a row is NaN when those parts have no coloured point."""
    out = np.full((2, 3), np.nan)
    for row, names in enumerate((("torso",), ("l_leg", "r_leg"))):
        hsv = [np.asarray(model.hsv[parts.index(n)], float) for n in names if n in parts]
        if not hsv:
            continue
        c = cone(np.concatenate(hsv))
        c = c[np.isfinite(c).all(axis=1)]
        if len(c):
            out[row] = c.mean(axis=0)
    return out


def load_signature(path) -> np.ndarray | None:
    """The signature of the colour model file ``path`` (its parts as the file names them);
    None when there is no such file."""
    from pathlib import Path

    from stratapose.backends.colour_model import ColourModel

    path = Path(path)
    if not path.is_file():
        return None
    with np.load(path) as npz:
        parts = [k[: -len("_hsv")] for k in npz.files if k.endswith("_hsv")]
    return person_signature(ColourModel.load(path, parts), parts)


def blob_signatures(rig, hsv_images: Sequence[np.ndarray], silhouettes: Sequence[np.ndarray], hull: Hull,
                    found: Sequence[Blob]) -> list[np.ndarray]:
    """Per blob, its (2, 3) cone colours (module docstring); NaN rows where no camera sees a
    cell of that band inside its silhouette.

    Parameters
    ----------
    rig : the cameras.
    hsv_images : per camera (h, w, 3) float HSV (hue degrees, s, v in [0, 1]).
    silhouettes : per camera (h, w) masks (non-zero: foreground).
    hull : the hull the blobs came from.
    found : the blobs.
    """
    out = []
    for blob in found:
        fa, fb, fh = hull.near(blob.floor_xy, RADIUS).floor_points().T
        sig = np.full((2, 3), np.nan)
        for row, (lo, hi) in enumerate(BANDS):
            pick = (fh >= lo * blob.height) & (fh <= hi * blob.height)
            if not pick.any():
                continue
            X = hull.floor.to_world(fa[pick], fb[pick], fh[pick])
            per_camera = []
            for cam, img, sil in zip(rig, hsv_images, silhouettes):
                w, h = cam.size
                uv = np.floor(cam.project(X) + 0.5).astype(np.int64)
                ok = (cam.depth(X) > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
                uv = uv[ok]
                uv = uv[np.asarray(sil)[uv[:, 1], uv[:, 0]] != 0]
                if len(uv) >= 5:
                    per_camera.append(cone(img[uv[:, 1], uv[:, 0]]).mean(axis=0))
            if per_camera:
                sig[row] = np.median(np.asarray(per_camera), axis=0)
        out.append(sig)
    return out


def colour_costs(people: Sequence[np.ndarray | None], found: Sequence[np.ndarray]) -> np.ndarray:
    """(P, B) colour distances: the mean over the bands both signatures have of their
    Euclidean distance; 0 for a person without a signature (``None``) or no common band."""
    out = np.zeros((len(people), len(found)))
    for p, a in enumerate(people):
        if a is None:
            continue
        for b, c in enumerate(found):
            both = np.isfinite(a).all(axis=1) & np.isfinite(c).all(axis=1)
            if both.any():
                out[p, b] = float(np.linalg.norm(a[both] - c[both], axis=1).mean())
    return out


def blob_colour_costs(rig, images: Sequence[np.ndarray], silhouettes: Sequence[np.ndarray], hull: Hull,
                      found: Sequence[Blob], people: Sequence[np.ndarray | None]) -> np.ndarray:
    """(P, B) colour distances (:func:`colour_costs`) of the signatures ``people`` to the blobs
    ``found`` of ``hull``, sampled from the BGR ``images`` (per camera, rig order)."""
    from stratapose.colour.hsv import to_hsv

    return colour_costs(people, blob_signatures(rig, [to_hsv(im) for im in images], silhouettes, hull, found))
