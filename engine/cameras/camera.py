"""Calibrated pinhole cameras with OpenCV's distortion model (rigs: :mod:`stratapose.cameras.rig`).

Conventions: world to camera ``x = R X + t``; camera x right, y down, z forward; ``K`` in
pixels; distortion ``k1 k2 p1 p2 k3`` (OpenCV's five-coefficient model, no skew, in
:mod:`stratapose.cameras.lens`); metres throughout. A projected point ``(u, v)`` is in the
image iff ``0 <= u + 0.5 < w`` and ``0 <= v + 0.5 < h``.

Everything here is float64 and vectorised over any leading axes: ``X`` may be
``(3,)``, ``(N, 3)``, ``(P, N, 3)``, ...
"""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Integral

import cv2
import numpy as np

from stratapose.cameras.lens import project_camera_coords, undistort_normalised
from stratapose.errors import CalibrationError

__all__ = ["Camera", "ROTATION_TOL"]

#: Largest accepted ``max |R^T R - I|`` for a camera rotation (whose det must also be +1).
ROTATION_TOL = 1e-6


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera (OpenCV conventions, metres).

    Parameters
    ----------
    name : str
        Camera name (non-empty, printable).
    size : (int, int)
        Image width and height in pixels.
    K : (3, 3) array
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, fx, fy > 0. Skew must be 0:
        OpenCV's projection model has none.
    dist : (5,) array
        ``k1 k2 p1 p2 k3``; a (4,) array means k3 = 0.
    R : (3, 3) array
        World-to-camera rotation, orthonormal with det +1 (to :data:`ROTATION_TOL`).
    t : (3,) array
        World-to-camera translation in metres: ``x_cam = R X + t``.

    Arrays are stored as read-only float64 copies. Invalid input raises
    :class:`~stratapose.errors.CalibrationError` naming the camera. Equality is
    exact equality of every field.
    """

    name: str
    size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    _rvec: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        name = self.name
        if not isinstance(name, str) or not name or not name.isprintable():
            raise CalibrationError(f"camera name must be a non-empty printable string, got {name!r}")
        where = f"camera {name!r}"

        size = self.size
        if (
            not isinstance(size, (tuple, list, np.ndarray))
            or len(size) != 2
            or not all(isinstance(s, Integral) and not isinstance(s, bool) for s in size)
            or not all(int(s) > 0 for s in size)
        ):
            raise CalibrationError(f"{where}: size must be two positive integers (w, h), got {size!r}")
        object.__setattr__(self, "size", (int(size[0]), int(size[1])))

        arrays = {}
        for key, shapes in (("K", [(3, 3)]), ("dist", [(5,), (4,)]), ("R", [(3, 3)]), ("t", [(3,)])):
            value = getattr(self, key)
            try:
                a = np.array(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise CalibrationError(f"{where}: {key} must be numbers, got {value!r} ({exc})") from None
            if a.shape not in shapes:
                want = " or ".join(str(s) for s in shapes)
                raise CalibrationError(f"{where}: {key} must have shape {want}, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise CalibrationError(f"{where}: {key} has non-finite values: {a.tolist()}")
            if key == "dist" and a.shape == (4,):
                a = np.append(a, 0.0)
            arrays[key] = a

        K = arrays["K"]
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CalibrationError(
                f"{where}: focal lengths must be positive, got fx={float(K[0, 0])!r}, fy={float(K[1, 1])!r}"
            )
        if K[0, 1] != 0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
            raise CalibrationError(
                f"{where}: K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (OpenCV's model has no skew), "
                f"got {K.tolist()}"
            )
        R = arrays["R"]
        err = float(np.abs(R.T @ R - np.eye(3)).max())
        det = float(np.linalg.det(R))
        if err > ROTATION_TOL or det < 0:  # near-orthonormal: det is +-1 and only its sign is in question
            raise CalibrationError(
                f"{where}: rotation is not orthonormal with det +1 (tolerance {ROTATION_TOL:g}): "
                f"max |R^T R - I| = {err:.3g}, det = {det:.9g}"
            )
        for key, a in arrays.items():
            object.__setattr__(self, key, _readonly(a))

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_rvec(
        cls,
        name: str,
        size: tuple[int, int],
        K: np.ndarray,
        dist: np.ndarray,
        rvec: np.ndarray,
        t: np.ndarray,
    ) -> Camera:
        """Camera from a Rodrigues rotation vector ``rvec (3,)`` (radians).

        The vector is kept, so :attr:`rvec` returns it exactly (writers round-trip).
        """
        try:
            r = np.array(rvec, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"camera {name!r}: rotation must be numbers, got {rvec!r} ({exc})") from None
        if r.shape != (3,):
            raise CalibrationError(f"camera {name!r}: rotation vector must have shape (3,), got shape {r.shape}")
        if not np.all(np.isfinite(r)):
            raise CalibrationError(f"camera {name!r}: rotation vector has non-finite values: {r.tolist()}")
        R = cv2.Rodrigues(r)[0]
        cam = cls(name, size, K, dist, R, t)
        object.__setattr__(cam, "_rvec", _readonly(r))
        return cam

    # -- derived quantities -------------------------------------------------------------------
    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.size[0]

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.size[1]

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues vector (3,) of ``R`` (the one given to :meth:`from_rvec` if any)."""
        if self._rvec is not None:
            return self._rvec
        return _readonly(cv2.Rodrigues(np.asarray(self.R))[0].reshape(3))

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates, (3,): ``-R^T t``."""
        return -(self.R.T @ self.t)

    @property
    def P(self) -> np.ndarray:
        """Projection matrix (3, 4) ``K [R | t]`` (exact only without distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    # -- geometry -----------------------------------------------------------------------------
    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points ``X (..., 3)`` to camera coordinates ``(..., 3)``."""
        X = np.asarray(X, dtype=np.float64)
        return X @ self.R.T + self.t

    def depth(self, X: np.ndarray) -> np.ndarray:
        """Camera z of world points ``X (..., 3)``, shape ``(...)``; > 0 in front.

        The same numbers as ``to_camera(X)[..., 2]`` (the z that :meth:`project` divides by).
        """
        return self.to_camera(X)[..., 2]

    def project(self, X: np.ndarray) -> np.ndarray:
        """Pixels ``(..., 2)`` of world points ``X (..., 3)``, with distortion.

        Identical in model to ``cv2.projectPoints``; points behind the camera are
        projected formally (test :meth:`depth` > 0).
        """
        K = self.K
        return project_camera_coords(self.to_camera(X), K[0, 0], K[1, 1], K[0, 2], K[1, 2], self.dist)

    def in_image(self, uv: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: pixel ``uv (..., 2)`` lies in the image (conventions' rule)."""
        uv = np.asarray(uv, dtype=np.float64)
        pu, pv = uv[..., 0] + 0.5, uv[..., 1] + 0.5
        return (pu >= 0) & (pu < self.size[0]) & (pv >= 0) & (pv < self.size[1])

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalised coordinates ``(..., 2)`` of pixels ``uv (..., 2)``.

        Newton iteration down to rounding level; NaN where the residual stays above
        :data:`~stratapose.cameras.lens.UNDISTORT_TOL` (1e-12 in normalised units, about 1e-9 px).
        """
        uv = np.asarray(uv, dtype=np.float64)
        K = self.K
        xd = (uv[..., 0] - K[0, 2]) / K[0, 0]
        yd = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x, y = undistort_normalised(xd, yd, self.dist)
        return np.stack([x, y], axis=-1)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit world directions ``(..., 3)`` of the rays through pixels ``uv (..., 2)``.

        The ray of a pixel starts at :attr:`centre`; distortion is removed first.
        """
        xy = self.undistort(uv)
        d_cam = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
        d = d_cam @ self.R  # R^T d_cam for each row
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def backproject(self, uv: np.ndarray, depth: np.ndarray | float) -> np.ndarray:
        """World points ``(..., 3)`` at camera z = ``depth`` (broadcast with ``uv[..., 0]``) on the
        rays through pixels ``uv (..., 2)``; inverse of :meth:`project` and :meth:`depth`."""
        xy = self.undistort(uv)
        z = np.asarray(depth, dtype=np.float64)
        x, y = np.broadcast_arrays(xy[..., 0] * z, xy[..., 1] * z)
        xc = np.stack([x, y, np.broadcast_to(z, x.shape)], axis=-1)
        return (xc - self.t) @ self.R

    # -- identity -----------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            self.name == other.name
            and self.size == other.size
            and all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("K", "dist", "R", "t"))
        )

    def __hash__(self) -> int:
        return hash((self.name, self.size) + tuple(getattr(self, k).tobytes() for k in ("K", "dist", "R", "t")))
