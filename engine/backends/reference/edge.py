"""NumPy twins of the edge kernels (``kernels/edge.cl``, ``kernels/contour.h``).

Contour extraction from rings and the linearised multi-view line search, vectorised over
particles, rings and contour points; the Python loops run over cameras and search steps.
Per contour point the values equal the kernel's bit for bit; the per-particle totals are
summed in float64 (the kernel sums in float32, in ring order).
"""

from __future__ import annotations

import numpy as np

from stratapose.backends.reference import ops
from stratapose.backends.packing.frame import FrameInputs
from stratapose.backends.packing.inputs import SceneInputs
from stratapose.backends.settings import CueSettings

F = np.float32
MAX_STEPS = 64


def contour_points(scene: SceneInputs, T_person: np.ndarray, person: int, part: int, c: int):
    """Contour points of one part in view c for every particle, in the kernel's order.

    Returns
    -------
    pi : (Q,) int
        Particle of each contour point (sorted; within a particle, by block, then slot, then
        ring within the block).
    X, Y, Z : (Q,) float32
        World positions.
    T : (Q, 12) float32
        The segment transform of each point.
    mx, my, mz : (Q,) float32
        Ring normals in segment coordinates (not normalised).
    """
    blk = scene.rings.blocked()
    k = scene.rings.n_parts * person + part
    b0, b1 = int(blk.part_block[k]), int(blk.part_block[k + 1])
    cam = scene.cameras.cam_f[c]
    ecx, ecy, ecz = cam[22], cam[23], cam[24]
    co = blk.coeffs.reshape(21, -1, 16)[:, b0:b1]  # (21, nb, 16)
    valid = blk.valid.reshape(-1, 16)[b0:b1] > F(0.5)
    T = T_person[:, blk.seg[b0:b1], :][:, :, None, :]  # (P, nb, 1, 12)
    ox, oy, oz = ecx - T[..., 9], ecy - T[..., 10], ecz - T[..., 11]
    ex, ey, ez = ops.inverse_rotate(T, ox, oy, oz)  # (P, nb, 1)
    g = co[18] - (co[9] * ex + co[10] * ey + co[11] * ez)  # (P, nb, 16)
    a = co[19] - (co[12] * ex + co[13] * ey + co[14] * ez)
    b = co[20] - (co[15] * ex + co[16] * ey + co[17] * ez)
    r2 = a * a + b * b
    d = r2 - g * g
    ok = valid & (d > F(0.0))
    q = np.sqrt(np.where(ok, d, F(0.0)))
    ir = F(1.0) / np.where(ok, r2, F(1.0))
    ga, gb = (-g) * a, (-g) * b
    slots = np.stack([np.stack([(ga - b * q) * ir, (gb + a * q) * ir]),
                      np.stack([(ga + b * q) * ir, (gb - a * q) * ir])], axis=2)  # (2, P, 2, nb, 16)
    okk = np.broadcast_to(ok[:, :, None, :], (ok.shape[0], ok.shape[1], 2, ok.shape[2]))
    pi, bi, si, li = np.nonzero(okk)  # particle, block, slot, lane
    cs, sn = slots[0][pi, si, bi, li], slots[1][pi, si, bi, li]

    def at(r):
        return co[r][bi, li] + cs * co[r + 3][bi, li] + sn * co[r + 6][bi, li]

    qx, qy, qz, mx, my, mz = (at(r) for r in (0, 1, 2, 9, 10, 11))
    Tq = T[pi, bi, 0]
    X, Y, Z = ops.pose(Tq, qx, qy, qz)
    return pi, X, Y, Z, Tq, mx, my, mz


def view_normals(cam: np.ndarray, X, Y, Z, Tq, mx, my, mz):
    """World normals of contour points made perpendicular to camera ``cam``'s view ray:
    (NX, NY, NZ, nn) with nn their length (not yet normalised), as the edge kernel."""
    NX, NY, NZ = ops.rotate(Tq, mx, my, mz)
    dx, dy, dz = X - cam[22], Y - cam[23], Z - cam[24]
    nd = NX * dx + NY * dy + NZ * dz
    dd = dx * dx + dy * dy + dz * dz
    with np.errstate(invalid="ignore", divide="ignore"):
        a = nd / dd
        NX, NY, NZ = NX - a * dx, NY - a * dy, NZ - a * dz
        nn = np.sqrt(NX * NX + NY * NY + NZ * NZ)
    return NX, NY, NZ, nn


def _in_v(idx, f, u0, v0, du, dv, use, cams, cami, bits) -> np.ndarray:
    """sp_in_v for the contour points ``idx`` at fractions ``f`` (camera order does not matter)."""
    inside = np.ones(len(idx), bool)
    for j in range(cams.shape[0]):
        pu = u0[j, idx] + f * du[j, idx]
        pv = v0[j, idx] + f * dv[j, idx]
        inimg = use[j, idx] & ops.in_image(cams[j], pu, pv)
        bit = np.ones(len(idx), bool)
        w = np.nonzero(inimg)[0]
        bit[w] = ops.sil_bit(bits, cami[j], pu[w].astype(np.int32), pv[w].astype(np.int32))
        inside &= bit
    return inside


def line_search(X, Y, Z, NX, NY, NZ, t_max: float, cams: np.ndarray, cami: np.ndarray,
                bits: np.ndarray) -> np.ndarray:
    """sp_edge_search for unit normals: (Q,) float32 values min(|t|, t_max) / t_max."""
    Q, C = len(X), cams.shape[0]
    tm = F(t_max)
    u0, v0, du, dv = (np.zeros((C, Q), F) for _ in range(4))
    use = np.zeros((C, Q), bool)
    S = np.zeros(Q, F)
    with np.errstate(invalid="ignore", over="ignore"):
        for j in range(C):
            cam = cams[j]
            xc, yc, z = ops.to_camera(cam, X, Y, Z)
            ax = tm * (cam[10] * NX + cam[11] * NY + cam[12] * NZ)
            ay = tm * (cam[13] * NX + cam[14] * NY + cam[15] * NZ)
            az = tm * (cam[16] * NX + cam[17] * NY + cam[18] * NZ)
            u = (z > F(0.0)) & (z + az > F(0.0)) & (z - az > F(0.0))
            use[j] = u
            pu0, pv0 = ops.pixel(cam, xc, yc, z)
            pup, pvp = ops.pixel(cam, xc + ax, yc + ay, z + az)
            u0[j], v0[j] = np.where(u, pu0, F(0)), np.where(u, pv0, F(0))
            for arr, d in ((du, pup - pu0), (dv, pvp - pv0)):
                d = np.where(u, d, F(0))
                arr[j] = d
                a = np.where(d < F(0.0), -d, d)
                S = np.where(u & (a > S), a, S)
    ns = np.where(S < F(MAX_STEPS), np.where(S < F(MAX_STEPS), S, F(0)).astype(np.int32) + 1, MAX_STEPS)
    ns = np.minimum(ns, MAX_STEPS)
    fns = ns.astype(F)
    allq = np.arange(Q)
    m0 = _in_v(allq, F(0.0) * fns, u0, v0, du, dv, use, cams, cami, bits)
    result = np.ones(Q, F)
    done = np.zeros(Q, bool)
    for k in range(1, MAX_STEPS + 1):
        idx = np.nonzero(~done & (k <= ns))[0]
        if not len(idx):
            break
        f = F(k) / fns[idx]
        plus = _in_v(idx, f, u0, v0, du, dv, use, cams, cami, bits)
        minus = _in_v(idx, -f, u0, v0, du, dv, use, cams, cami, bits)
        hit = idx[(plus != m0[idx]) | (minus != m0[idx])]
        result[hit] = (F(k) - F(0.5)) / fns[hit]
        done[hit] = True
    return result


def edge_part(scene: SceneInputs, frame: FrameInputs, T_person: np.ndarray, person: int, part: int,
              c: int, mode: str, st: CueSettings) -> tuple[np.ndarray, np.ndarray]:
    """One (person, part, camera) row of the edge kernels for all particles.

    Parameters
    ----------
    T_person : (P, S, 12) float32
        The person's transforms (S = ``scene.n_segments``).
    mode
        ``"search"`` (edge) or ``"dt"`` (edge-dt).

    Returns
    -------
    sum, count : (P,) float32
    """
    P = T_person.shape[0]
    cams, cami = scene.cameras.cam_f, scene.cameras.cam_i
    cam = cams[c]
    pi, X, Y, Z, Tq, mx, my, mz = contour_points(scene, T_person, person, part, c)
    ok, ix, iy, zc = ops.project(cam, X, Y, Z)
    qp = cami[c, 2] + iy * cami[c, 0] + ix
    if frame.occ is not None:
        with np.errstate(invalid="ignore"):
            ok &= ~(zc > frame.occ[person][qp] + F(st.occlusion_margin))
    if frame.body is not None:
        ok &= ~ops.body_hides(frame.body[person][qp], part, zc, st.occlusion_margin)
    tm = F(st.t_max)
    if mode == "dt":
        k = np.nonzero(ok)[0]
        dm = frame.dist[qp[k]] * zc[k] / cam[27]
        val = np.where(dm < tm, dm / tm, F(1.0))
    else:
        NX, NY, NZ, nn = view_normals(cam, X, Y, Z, Tq, mx, my, mz)
        k = np.nonzero(ok & (nn > F(0.0)))[0]
        n = nn[k]
        val = line_search(X[k], Y[k], Z[k], NX[k] / n, NY[k] / n, NZ[k] / n, st.t_max, cams, cami, frame.bits)
    s = np.bincount(pi[k], weights=val.astype(np.float64), minlength=P).astype(F)
    n = np.bincount(pi[k], minlength=P).astype(F)
    return s, n
