"""Shape primitives: closed convex solids in segment coordinates, ray-cast in closed form.

Every segment of a body model is a union of these primitives given in its own frame
(``kinematics.segment_transforms``: world = ``R p + t``):

- :class:`Ellipsoid` ``(centre (3,), semi_axes (3,))``, axis-aligned in the segment frame.
- :class:`Frustum` ``(z0, z1, r0, r1, axis=2)``: round truncated cone along a segment axis
  (z by default) from ``z0`` to ``z1``, radius linear from ``r0`` to ``r1``, flat caps.
- :class:`EllipticCylinder` ``(y0, y1, a, b)``: along segment y, semi-axis ``a`` along x and
  ``b`` along z, flat caps.

Every primitive has ``inside(p) -> bool``, ``implicit(p)`` (< 0 inside, 0 on the surface),
``normal(p)``, ``ray_intersect(o, d) -> (t_near, t_far)`` (closed form, ``inf`` where missed),
``bounds() -> (lo, hi)``, ``area()``, ``sample_surface(count) -> (points, normals)`` and
``contour(cam, spacing) -> (points, normals, valid)``.

Surface sampling of one primitive (``_sample_primitive``, ``_total_area``): a deterministic
low-discrepancy (R-sequence) grid on each surface patch, thinned to uniform density by area.
Part surface grids built from it are in :mod:`stratapose.body.surface`, the default body in
:mod:`stratapose.body.shapes` and occluding contours in :mod:`stratapose.body.contours`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Primitive",
    "Ellipsoid",
    "Frustum",
    "EllipticCylinder",
    "DEFAULT_SPACING",
]

DEFAULT_SPACING = 0.02
_G3 = 1.2207440846057596  # R-sequence constant for 3 dimensions (x^4 = x + 1)
_ALPHA = np.array([1 / _G3, 1 / _G3**2, 1 / _G3**3])


def _rseq(n: int) -> np.ndarray:
    """(n, 3) low-discrepancy points in [0, 1)^3 (Roberts' R3 sequence)."""
    i = np.arange(1, n + 1, dtype=float)[:, None]
    return np.mod(0.5 + i * _ALPHA, 1.0)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _orthonormal_pair(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (..., 3) perpendicular to unit w and to each other."""
    ex = np.broadcast_to([1.0, 0.0, 0.0], w.shape)
    ey = np.broadcast_to([0.0, 1.0, 0.0], w.shape)
    pick = np.where((np.abs(w[..., 0]) < 0.9)[..., None], ex, ey)
    e1 = _normalize(pick - _dot(pick, w)[..., None] * w)
    return e1, np.cross(w, e1)


class _Surface:
    """Area and deterministic surface sampling shared by all primitives."""

    def area(self) -> float:
        """Surface area (m^2), integrated numerically over the surface patches."""
        return _total_area([self])

    def sample_surface(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """About ``count`` surface points (M, 3) and outward unit normals (M, 3), uniform by
        area, from a deterministic R-sequence grid (segment coordinates)."""
        return _sample_primitive(self, float(count) / self.area())


# --------------------------------------------------------------------------------------
# Primitives
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ellipsoid(_Surface):
    """Axis-aligned ellipsoid ``sum(((p - centre) / semi_axes)^2) <= 1`` in segment coordinates."""

    centre: tuple[float, float, float]
    semi_axes: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(float(x) for x in self.centre))
        object.__setattr__(self, "semi_axes", tuple(float(x) for x in self.semi_axes))
        if len(self.centre) != 3 or len(self.semi_axes) != 3 or min(self.semi_axes) <= 0:
            raise ValueError(f"Ellipsoid needs a 3-vector centre and 3 positive semi-axes, got {self}")

    @property
    def _c(self) -> np.ndarray:
        return np.asarray(self.centre)

    @property
    def _s(self) -> np.ndarray:
        return np.asarray(self.semi_axes)

    def implicit(self, p: np.ndarray) -> np.ndarray:
        """(...) ``|(p - c) / s| - 1``: negative inside, 0 on the surface."""
        return np.linalg.norm((np.asarray(p, float) - self._c) / self._s, axis=-1) - 1.0

    def inside(self, p: np.ndarray) -> np.ndarray:
        """(...) bool, strictly inside."""
        return self.implicit(p) < 0.0

    def normal(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) outward unit normal at (or near) surface points ``p (..., 3)``."""
        return _normalize((np.asarray(p, float) - self._c) / self._s**2)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box ``(lo (3,), hi (3,))``."""
        return self._c - self._s, self._c + self._s

    def ray_intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Entry and exit parameters (...) of the line ``o + t d`` (d need not be unit).

        ``(inf, inf)`` where the line misses or the solid lies wholly behind ``o``
        (``t_far < 0``); ``t_near < 0`` when ``o`` is inside.
        """
        o = (np.asarray(o, float) - self._c) / self._s
        d = np.asarray(d, float) / self._s
        a = _dot(d, d)
        b = _dot(o, d)
        c = _dot(o, o) - 1.0
        disc = b * b - a * c
        hit = (disc >= 0.0) & (a > 0.0)
        sq = np.sqrt(np.where(hit, disc, 0.0))
        asafe = np.where(a > 0.0, a, 1.0)
        t0 = (-b - sq) / asafe
        t1 = (-b + sq) / asafe
        hit &= t1 >= 0.0
        return np.where(hit, t0, np.inf), np.where(hit, t1, np.inf)

    def surface_patches(self):
        """List of ``f(u, v) -> (points, normals, area_density)`` over the unit square."""

        def patch(u, v):
            z = 1.0 - 2.0 * u
            rho = np.sqrt(np.maximum(1.0 - z * z, 0.0))
            phi = 2.0 * np.pi * v
            q = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)
            s = self._s
            jac = 4.0 * np.pi * np.sqrt(
                (s[1] * s[2] * q[..., 0]) ** 2 + (s[0] * s[2] * q[..., 1]) ** 2 + (s[0] * s[1] * q[..., 2]) ** 2
            )
            return self._c + s * q, _normalize(q / s), jac

        return [patch]

    def contour_count(self, spacing: float) -> int:
        """Fixed number of contour samples (the longest possible contour / spacing)."""
        return max(8, int(np.ceil(2.0 * np.pi * max(self.semi_axes) / spacing)))

    def contour(self, cam: np.ndarray, spacing: float):
        """Occluding contour from camera centres ``cam (B, 3)`` (segment coordinates).

        The contour of the unit sphere seen from ``C'`` is the circle ``p . C' = 1``; the
        affine map to the ellipsoid keeps tangency. Samples are spread along the 3D ellipse
        with a warp that equalises the spacing at the ends of its axes.

        Returns
        -------
        points (B, n, 3), normals (B, n, 3) unit, valid (B, n) bool.
        """
        n = self.contour_count(spacing)
        s = self._s
        cp = (np.asarray(cam, float) - self._c) / s  # (B, 3)
        r2 = _dot(cp, cp)
        valid = r2 > 1.0 + 1e-12
        r2s = np.where(valid, r2, 4.0)
        w = cp / np.sqrt(r2s)[:, None]
        m = cp / r2s[:, None]
        rho = np.sqrt(1.0 - 1.0 / r2s)
        e1, e2 = _orthonormal_pair(w)
        A = s * e1 * rho[:, None]
        B = s * e2 * rho[:, None]
        # principal axes of the 3D ellipse m + A cos + B sin
        th0 = 0.5 * np.arctan2(2 * _dot(A, B), _dot(A, A) - _dot(B, B))
        A2 = A * np.cos(th0)[:, None] + B * np.sin(th0)[:, None]
        B2 = -A * np.sin(th0)[:, None] + B * np.cos(th0)[:, None]
        ratio = np.sqrt(np.linalg.norm(A2, axis=1) / np.maximum(np.linalg.norm(B2, axis=1), 1e-300))
        phi = 2.0 * np.pi * (np.arange(n) + 0.5) / n
        th = np.arctan2(ratio[:, None] * np.sin(phi), np.cos(phi))  # (B, n)
        # unit-sphere points: rotate the same parameter back to (e1, e2)
        ang = th + th0[:, None]
        q = m[:, None, :] + rho[:, None, None] * (np.cos(ang)[..., None] * e1[:, None] + np.sin(ang)[..., None] * e2[:, None])
        pts = self._c + s * q
        nrm = _normalize(q / s)
        return pts, nrm, np.broadcast_to(valid[:, None], (len(cp), n)).copy()


class _Tapered(_Surface):
    """Shared geometry of Frustum and EllipticCylinder: a solid whose cross-section normal to
    segment axis ``axis`` is the ellipse ``(u/ex)^2 + (v/ey)^2 <= r(z)^2``, ``r`` linear from
    ``r0`` at ``z0`` to ``r1`` at ``z1``, between flat caps."""

    def _geom(self) -> tuple[int, float, float, float, float, float, float, tuple[bool, bool]]:
        raise NotImplementedError

    def _cross(self) -> tuple[int, int, int]:
        k = self._geom()[0]
        return ((1, 2, 0), (0, 2, 1), (0, 1, 2))[k]

    def _split(self, p: np.ndarray):
        """(U, V, z) scaled coordinates of points (..., 3)."""
        _, _, _, _, _, ex, ey, _ = self._geom()
        i, j, k = self._cross()
        p = np.asarray(p, float)
        return p[..., i] / ex, p[..., j] / ey, p[..., k]

    def _join(self, U, V, z) -> np.ndarray:
        _, _, _, _, _, ex, ey, _ = self._geom()
        i, j, k = self._cross()
        out = np.empty(np.broadcast_shapes(np.shape(U), np.shape(V), np.shape(z)) + (3,))
        out[..., i] = U * ex
        out[..., j] = V * ey
        out[..., k] = z
        return out

    def _slope(self) -> float:
        _, z0, z1, r0, r1, _, _, _ = self._geom()
        return (r1 - r0) / (z1 - z0)

    def _radius(self, z):
        _, z0, _, r0, _, _, _, _ = self._geom()
        return r0 + self._slope() * (z - z0)

    def _lateral_normal(self, U, V, z) -> np.ndarray:
        """Outward unit normals of the lateral surface at scaled points."""
        _, _, _, _, _, ex, ey, _ = self._geom()
        rho = np.sqrt(U * U + V * V)
        rs = np.where(rho > 0, rho, 1.0)
        cu = np.where(rho > 0, U / rs, 1.0)
        cv = np.where(rho > 0, V / rs, 0.0)
        return _normalize(self._join(cu / ex / ex, cv / ey / ey, -self._slope() * np.ones_like(U)))

    def implicit(self, p: np.ndarray) -> np.ndarray:
        """(...) max of the cap and lateral defects (about metres): < 0 inside, 0 on the surface."""
        _, z0, z1, _, _, ex, ey, _ = self._geom()
        U, V, z = self._split(p)
        lat = (np.sqrt(U * U + V * V) - self._radius(z)) * min(ex, ey) / np.sqrt(1.0 + self._slope() ** 2)
        return np.maximum(np.maximum(z0 - z, z - z1), lat)

    def inside(self, p: np.ndarray) -> np.ndarray:
        """(...) bool, strictly inside."""
        return self.implicit(p) < 0.0

    def normal(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) outward unit normal at surface points: of the nearest of lateral and caps."""
        k, z0, z1, _, _, _, _, _ = self._geom()
        U, V, z = self._split(p)
        _, _, _, _, _, ex, ey, _ = self._geom()
        lat = np.abs(np.sqrt(U * U + V * V) - self._radius(z)) * min(ex, ey) / np.sqrt(1.0 + self._slope() ** 2)
        axis = np.zeros(3)
        axis[k] = 1.0
        n = self._lateral_normal(U, V, z)
        d0, d1 = np.abs(z - z0), np.abs(z - z1)
        n = np.where(((d0 < lat) & (d0 <= d1))[..., None], -axis, n)
        return np.where(((d1 < lat) & (d1 < d0))[..., None], axis, n)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box ``(lo (3,), hi (3,))``."""
        _, z0, z1, r0, r1, ex, ey, _ = self._geom()
        r = max(r0, r1)
        return self._join(-r, -r, z0), self._join(r, r, z1)

    def ray_intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Entry and exit parameters (...) of the line ``o + t d`` (see Ellipsoid.ray_intersect).

        Candidates are the lateral quadric's roots inside the slab and the cap-plane crossings
        inside the cap ellipses; the solid is convex, so the hit interval is [min, max].
        """
        _, z0, z1, r0, r1, _, _, _ = self._geom()
        Ou, Ov, Oz = self._split(o)
        Du, Dv, Dz = self._split(d)
        kk = self._slope()
        A = r0 + kk * (Oz - z0)
        B = kk * Dz
        qa = Du * Du + Dv * Dv - B * B
        qb = Ou * Du + Ov * Dv - A * B
        qc = Ou * Ou + Ov * Ov - A * A
        scale = Du * Du + Dv * Dv + Dz * Dz
        tol = 1e-9 * (z1 - z0)
        quad = np.abs(qa) > 1e-12 * scale
        disc = qb * qb - qa * qc
        sq = np.sqrt(np.maximum(disc, 0.0))
        qas = np.where(quad, qa, 1.0)
        lin = ~quad & (np.abs(qb) > 1e-300)
        qbs = np.where(lin, qb, 1.0)
        ta = np.where(quad, (-qb - sq) / qas, -qc / (2 * qbs))
        tb = np.where(quad, (-qb + sq) / qas, -qc / (2 * qbs))
        ok_root = np.where(quad, disc >= 0.0, lin)
        cands, oks = [], []
        for t in (ta, tb):
            z = Oz + t * Dz
            cands.append(t)
            oks.append(ok_root & (z >= z0 - tol) & (z <= z1 + tol) & (A + B * t >= -tol))
        moving = np.abs(Dz) > 0
        dzs = np.where(moving, Dz, 1.0)
        for zc, rc in ((z0, r0), (z1, r1)):
            t = (zc - Oz) / dzs
            uu, vv = Ou + t * Du, Ov + t * Dv
            cands.append(t)
            oks.append(moving & (uu * uu + vv * vv <= rc * rc * (1 + 1e-12) + 1e-300))
        C = np.stack(cands, axis=-1)
        K = np.stack(oks, axis=-1)
        t_near = np.min(np.where(K, C, np.inf), axis=-1)
        t_far = np.max(np.where(K, C, -np.inf), axis=-1)
        hit = np.isfinite(t_near) & (t_far >= 0.0)
        return np.where(hit, t_near, np.inf), np.where(hit, t_far, np.inf)

    def surface_patches(self):
        """Lateral surface and the two caps: ``f(u, v) -> (points, normals, area_density)``."""
        k, z0, z1, r0, r1, ex, ey, _ = self._geom()
        axis = np.zeros(3)
        axis[k] = 1.0

        def lateral(u, v):
            z = z0 + u * (z1 - z0)
            r = self._radius(z)
            phi = 2.0 * np.pi * v
            c, s = np.cos(phi), np.sin(phi)
            p = self._join(r * c, r * s, z)
            du = self._join(self._slope() * (z1 - z0) * c, self._slope() * (z1 - z0) * s, np.full_like(z, z1 - z0))
            dv = self._join(-2 * np.pi * r * s, 2 * np.pi * r * c, np.zeros_like(z))
            jac = np.linalg.norm(np.cross(du, dv), axis=-1)
            return p, self._lateral_normal(c, s, z), jac

        def cap(zc, rc, sign):
            def f(u, v):
                rho = rc * np.sqrt(u)
                phi = 2.0 * np.pi * v
                p = self._join(rho * np.cos(phi), rho * np.sin(phi), np.full_like(u, zc))
                return p, np.broadcast_to(sign * axis, p.shape), np.full_like(u, np.pi * rc * rc * ex * ey)

            return f

        out = [lateral]
        if r0 > 0:
            out.append(cap(z0, r0, -1.0))
        if r1 > 0:
            out.append(cap(z1, r1, 1.0))
        return out

    def _counts(self, spacing: float) -> tuple[int, int, int]:
        _, z0, z1, r0, r1, ex, ey, rims = self._geom()
        e = max(ex, ey)
        n_line = max(2, int(np.ceil(np.hypot(z1 - z0, e * (r1 - r0)) / spacing)) + 1)
        n0 = max(8, int(np.ceil(2 * np.pi * e * r0 / spacing))) if (rims[0] and r0 > 0) else 0
        n1 = max(8, int(np.ceil(2 * np.pi * e * r1 / spacing))) if (rims[1] and r1 > 0) else 0
        return n_line, n0, n1

    def contour_count(self, spacing: float) -> int:
        """Fixed number of contour samples: two generator lines plus the cap rims."""
        n_line, n0, n1 = self._counts(spacing)
        return 2 * n_line + n0 + n1

    def contour(self, cam: np.ndarray, spacing: float):
        """Occluding contour from camera centres ``cam (B, 3)`` (segment coordinates).

        Lateral: the two generators whose tangent plane contains the camera, from
        ``rho cos(phi - psi) = r(z_cam)`` in scaled coordinates (tangency is affine invariant).
        Rims: rim points where the cap and the lateral surface face opposite ways as seen from
        the camera; their normal is the positive mix of the two normals perpendicular to the
        view ray.

        Returns
        -------
        points (B, n, 3), normals (B, n, 3) unit, valid (B, n) bool.
        """
        k, z0, z1, r0, r1, _, _, _ = self._geom()
        n_line, n0, n1 = self._counts(spacing)
        cam = np.asarray(cam, float)
        Cu, Cv, Cz = self._split(cam)
        rho = np.hypot(Cu, Cv)
        q = self._radius(Cz)
        ok = rho > np.abs(q) + 1e-12
        psi = np.arctan2(Cv, Cu)
        dphi = np.arccos(np.clip(q / np.where(ok, rho, 1.0), -1.0, 1.0))
        s = np.linspace(0.0, 1.0, n_line)
        z = z0 + s * (z1 - z0)
        r = self._radius(z)
        pts, nrm, val = [], [], []
        for sign in (1.0, -1.0):
            phi = (psi + sign * dphi)[:, None]
            U, V = r * np.cos(phi), r * np.sin(phi)
            zz = np.broadcast_to(z, U.shape)
            pts.append(self._join(U, V, zz))
            nrm.append(self._lateral_normal(np.cos(phi) * np.ones_like(U), np.sin(phi) * np.ones_like(U), zz))
            val.append(np.broadcast_to(ok[:, None], U.shape))
        axis = np.zeros(3)
        axis[k] = 1.0
        for zc, rc, nr, sgn in ((z0, r0, n0, -1.0), (z1, r1, n1, 1.0)):
            if nr == 0:
                continue
            phi = 2 * np.pi * (np.arange(nr) + 0.5) / nr
            p = self._join(rc * np.cos(phi), rc * np.sin(phi), np.full(nr, zc))  # (nr, 3)
            nl = self._lateral_normal(np.cos(phi), np.sin(phi), np.full(nr, zc))
            view = p[None] - cam[:, None, :]  # (B, nr, 3)
            a = _dot(view, sgn * axis)
            b = _dot(view, nl[None])
            mix = _normalize(np.abs(a)[..., None] * nl[None] + np.abs(b)[..., None] * (sgn * axis))
            pts.append(np.broadcast_to(p, view.shape))
            nrm.append(mix)
            val.append((a * b < 0.0))
        return (np.concatenate(pts, axis=1), np.concatenate(nrm, axis=1), np.concatenate(val, axis=1))


@dataclass(frozen=True)
class Frustum(_Tapered):
    """Round truncated cone along segment axis ``axis`` (2 = z) from ``z0`` to ``z1`` (z0 < z1),
    radius linear from ``r0`` to ``r1`` (>= 0, not both 0), flat caps. ``rims`` says whether
    the cap rims at z0 / z1 contribute contour samples (off where a cap is always covered)."""

    z0: float
    z1: float
    r0: float
    r1: float
    axis: int = 2
    rims: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        if not (self.z1 > self.z0 and self.r0 >= 0 and self.r1 >= 0 and max(self.r0, self.r1) > 0):
            raise ValueError(f"Frustum needs z0 < z1 and radii >= 0 (not both 0), got {self}")
        if self.axis not in (0, 1, 2):
            raise ValueError(f"Frustum axis must be 0, 1 or 2, got {self.axis}")

    def _geom(self):
        return (self.axis, float(self.z0), float(self.z1), float(self.r0), float(self.r1), 1.0, 1.0, tuple(self.rims))


@dataclass(frozen=True)
class EllipticCylinder(_Tapered):
    """Elliptic cylinder along segment y from ``y0`` to ``y1``, semi-axis ``a`` along x and ``b``
    along z, flat caps (``rims`` as for Frustum)."""

    y0: float
    y1: float
    a: float
    b: float
    rims: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        if not (self.y1 > self.y0 and self.a > 0 and self.b > 0):
            raise ValueError(f"EllipticCylinder needs y0 < y1 and a, b > 0, got {self}")

    def _geom(self):
        return (1, float(self.y0), float(self.y1), 1.0, 1.0, float(self.a), float(self.b), tuple(self.rims))


Primitive = Ellipsoid | Frustum | EllipticCylinder


# --------------------------------------------------------------------------------------
# Surface sampling
# --------------------------------------------------------------------------------------
def _sample_primitive(prim: Primitive, density: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals at about ``density`` per m^2, deterministic (R3 grid + thinning)."""
    pts, nrm = [], []
    probe = _rseq(1024)
    for patch in prim.surface_patches():
        _, _, jac_probe = patch(probe[:, 0], probe[:, 1])
        jmax = float(jac_probe.max()) * 1.02 + 1e-300
        jmean = float(jac_probe.mean())
        want = density * jmean
        m = int(np.ceil(want * jmax / max(jmean, 1e-300)))
        if m <= 0:
            continue
        g = _rseq(m)
        p, n, jac = patch(g[:, 0], g[:, 1])
        keep = g[:, 2] * jmax < jac
        pts.append(p[keep])
        nrm.append(np.asarray(n)[keep])
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(nrm)


def _total_area(prims: list[Primitive]) -> float:
    """Summed area: midpoint rule on a 200 x 200 grid of each patch (exact where the density is
    linear in u, as on cones and caps)."""
    g = (np.arange(200) + 0.5) / 200
    u, v = np.meshgrid(g, g, indexing="ij")
    return float(sum(np.mean(f(u.ravel(), v.ravel())[2]) for p in prims for f in p.surface_patches()))
