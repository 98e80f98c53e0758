"""Ordered camera rigs: :class:`CameraRig`, cameras with unique names, stacked geometry.

Everything here is float64 and vectorised over any leading axes, as in
:mod:`stratapose.cameras.camera`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from numbers import Integral

import numpy as np

from stratapose.cameras.camera import Camera
from stratapose.cameras.lens import project_camera_coords
from stratapose.errors import CalibrationError

__all__ = ["CameraRig"]


class CameraRig:
    """An ordered, immutable collection of cameras with unique names.

    Parameters
    ----------
    cameras : sequence of Camera
        In file order; at least one.
    """

    __slots__ = ("_cameras", "_index", "_stacked")

    def __init__(self, cameras: Sequence[Camera]):
        cams = tuple(cameras)
        if not cams:
            raise CalibrationError("a camera rig needs at least one camera, got none")
        for c in cams:
            if not isinstance(c, Camera):
                raise CalibrationError(f"a camera rig holds Camera objects, got {type(c).__name__}")
        index: dict[str, int] = {}
        for i, c in enumerate(cams):
            if c.name in index:
                raise CalibrationError(f"camera name {c.name!r} appears more than once in the rig")
            index[c.name] = i
        self._cameras = cams
        self._index = index
        self._stacked: dict[str, np.ndarray] | None = None

    # -- container ----------------------------------------------------------------------------
    @property
    def cameras(self) -> tuple[Camera, ...]:
        """The cameras, in order."""
        return self._cameras

    @property
    def names(self) -> tuple[str, ...]:
        """Camera names, in order."""
        return tuple(c.name for c in self._cameras)

    def __len__(self) -> int:
        return len(self._cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self._cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            if key not in self._index:
                raise CalibrationError(f"no camera named {key!r}; the rig has {list(self.names)}")
            return self._cameras[self._index[key]]
        if isinstance(key, Integral) and not isinstance(key, bool):
            return self._cameras[int(key)]
        raise TypeError(f"cameras are indexed by int or name, got {type(key).__name__}")

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CameraRig):
            return NotImplemented
        return self._cameras == other._cameras

    def __hash__(self) -> int:
        return hash(self._cameras)

    def __repr__(self) -> str:
        return f"CameraRig({list(self.names)})"

    def select(self, names: Sequence[str]) -> CameraRig:
        """A new rig with the cameras ``names``, in that order.

        Unknown or repeated names raise :class:`CalibrationError` (listing the known names).
        """
        if isinstance(names, str):
            names = [names]
        names = list(names)
        unknown = [n for n in names if n not in self._index]
        if unknown:
            raise CalibrationError(f"unknown camera name(s) {unknown}; the rig has {list(self.names)}")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise CalibrationError(f"camera name(s) {repeated} selected more than once")
        return CameraRig([self._cameras[self._index[n]] for n in names])

    # -- stacked geometry ---------------------------------------------------------------------
    def _stack(self) -> dict[str, np.ndarray]:
        if self._stacked is None:
            stacked = {k: np.stack([getattr(c, k) for c in self._cameras]) for k in ("K", "dist", "R", "t")}
            for v in stacked.values():
                v.setflags(write=False)
            self._stacked = stacked
        return self._stacked

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """Camera coordinates ``(C, ..., 3)`` of world points ``X (..., 3)`` in every camera."""
        X = np.asarray(X, dtype=np.float64)
        if X.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {X.shape}")
        # one matrix product per camera (not per point): identical to Camera.to_camera bit for bit
        return np.stack([cam.to_camera(X) for cam in self._cameras])

    def depth(self, X: np.ndarray) -> np.ndarray:
        """Camera z ``(C, ...)`` of world points ``X (..., 3)`` in every camera."""
        return self.to_camera(X)[..., 2]

    def project(self, X: np.ndarray) -> np.ndarray:
        """Pixels ``(C, ..., 2)`` of world points ``X (..., 3)`` in every camera.

        ``(N, 3) -> (C, N, 2)``, ``(P, N, 3) -> (C, P, N, 2)``; same values as
        ``rig[c].project(X)``.
        """
        xc = self.to_camera(X)
        s = self._stack()
        C = len(self)
        bshape = (C,) + (1,) * (xc.ndim - 2)
        K = s["K"]
        return project_camera_coords(
            xc,
            K[:, 0, 0].reshape(bshape),
            K[:, 1, 1].reshape(bshape),
            K[:, 0, 2].reshape(bshape),
            K[:, 1, 2].reshape(bshape),
            s["dist"].reshape(bshape + (5,)),
        )

    def packed_float32(self) -> dict[str, np.ndarray]:
        """Camera parameters for the OpenCL kernels: new C-contiguous arrays on every call.

        Returns
        -------
        dict with ``K (C, 3, 3)``, ``dist (C, 5)``, ``R (C, 3, 3)``, ``t (C, 3)``
        float32 (each the float64 value rounded to float32) and ``size (C, 2)``
        int32 (w, h).
        """
        packed = {k: np.array(v, dtype=np.float32, order="C") for k, v in self._stack().items()}
        packed["size"] = np.array([c.size for c in self._cameras], dtype=np.int32, order="C")
        return packed
