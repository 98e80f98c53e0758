/* Edge cues C_e (method notes, Cues): `edge` (the paper's multi-view line search) and
 * `edge_dt` (distance to the silhouette boundary from a per-frame distance transform).
 *
 * Launch geometry (both kernels): 1D. global = n_people * n_layer * n_cameras * n_particles
 * rounded up to a multiple of the local size (16-64); work item
 * i = ((person * n_layer + l) * n_cameras + c) * n_particles + particle, items past the end
 * return at once. One item extracts the occluding contour of part layer_parts[l] in view c
 * from the part's contour rings, 16 rings at a time (contour.h), and scores every contour
 * point that is in front of camera c, in its image and (use_occ) not deeper than the
 * person's occluder depth map there by more than `margin`.
 * Output: out_sum[i] = sum over those points of min(|t|, t_max) / t_max, out_count[i] = their
 * number (float32); the host sums both over cameras.
 */
#include "common.h"
#include "vec16.h"
#include "contour.h"

/* mode 0: multi-view line search; mode 1: distance transform. Inlined into both kernels. */
inline void sp_edge_item(int mode, int i,
                         __global const float* transforms, __global const float* rings,
                         __global const int* ring_seg, __global const float* ring_valid,
                         __global const int* part_block, int K, __global const int* layer_parts,
                         __global const float* cams, __global const int* cami,
                         __global const uint* sil_bits, __global const float* dist,
                         __global const float* occ, __global float* out_sum,
                         __global float* out_count, int n_layer, int n_particles,
                         int n_cameras, int NT, int n_pix, int use_occ, float margin, float t_max)
{
    int p = i % n_particles;
    int r1 = i / n_particles;
    int c = r1 % n_cameras;
    int r2 = r1 / n_cameras;
    int l = r2 % n_layer;
    int person = r2 / n_layer;
    int part = layer_parts[l];
    int b0 = part_block[person * 5 + part];
    int b1 = part_block[person * 5 + part + 1];
    __global const float* Tp = transforms + (person * n_particles + p) * (SP_SEGMENTS * SP_TRANSFORM_STRIDE);
    __global const float* cam = cams + c * SP_CAM_STRIDE;
    __global const int* ci = cami + c * SP_CAMI_STRIDE;
    int occ_base = use_occ ? person * n_pix : 0;
    float ecx = cam[22], ecy = cam[23], ecz = cam[24];
    int16 lane = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    float total = 0.0f;
    int count = 0;
    for (int b = b0; b < b1; ++b) {
        __global const float* T = Tp + ring_seg[b] * SP_TRANSFORM_STRIDE;
        float ox = ecx - T[9], oy = ecy - T[10], oz = ecz - T[11];
        float ex = SP_INV_X(T, ox, oy, oz);
        float ey = SP_INV_Y(T, ox, oy, oz);
        float ez = SP_INV_Z(T, ox, oy, oz);
        int base = b * K * SP_LANES;
        /* scan the pairs (k, k + 1 mod K): the first two sign changes of every ring; keep their
         * sample values and positions (selects, no division or gather in the loop) */
        float16 pax = SP_LOAD16(rings + base), pay = SP_LOAD16(rings + NT + base);
        float16 paz = SP_LOAD16(rings + 2 * NT + base);
        float16 sa = SP_LOAD16(rings + 3 * NT + base) * (pax - ex)
                   + SP_LOAD16(rings + 4 * NT + base) * (pay - ey)
                   + SP_LOAD16(rings + 5 * NT + base) * (paz - ez);
        int16 cnt = 0, k1 = 0, k2 = 0;
        float16 sa1 = 0.0f, sb1 = 1.0f, sa2 = 0.0f, sb2 = 1.0f;
        float16 a1x = 0.0f, a1y = 0.0f, a1z = 0.0f, b1x = 0.0f, b1y = 0.0f, b1z = 0.0f;
        float16 a2x = 0.0f, a2y = 0.0f, a2z = 0.0f, b2x = 0.0f, b2y = 0.0f, b2z = 0.0f;
        for (int k = 0; k < K; ++k) {
            int o = base + (k + 1 < K ? k + 1 : 0) * SP_LANES;
            float16 pbx = SP_LOAD16(rings + o), pby = SP_LOAD16(rings + NT + o);
            float16 pbz = SP_LOAD16(rings + 2 * NT + o);
            float16 sb = SP_LOAD16(rings + 3 * NT + o) * (pbx - ex)
                       + SP_LOAD16(rings + 4 * NT + o) * (pby - ey)
                       + SP_LOAD16(rings + 5 * NT + o) * (pbz - ez);
            int16 cross = (sa < 0.0f) ^ (sb < 0.0f);
            int16 to1 = cross & (cnt == 0), to2 = cross & (cnt == 1);
            k1 = to1 ? k : k1;
            sa1 = to1 ? sa : sa1;
            sb1 = to1 ? sb : sb1;
            a1x = to1 ? pax : a1x; a1y = to1 ? pay : a1y; a1z = to1 ? paz : a1z;
            b1x = to1 ? pbx : b1x; b1y = to1 ? pby : b1y; b1z = to1 ? pbz : b1z;
            k2 = to2 ? k : k2;
            sa2 = to2 ? sa : sa2;
            sb2 = to2 ? sb : sb2;
            a2x = to2 ? pax : a2x; a2y = to2 ? pay : a2y; a2z = to2 ? paz : a2z;
            b2x = to2 ? pbx : b2x; b2y = to2 ? pby : b2y; b2z = to2 ? pbz : b2z;
            cnt -= cross;
            sa = sb;
            pax = pbx; pay = pby; paz = pbz;
        }
        int16 rvalid = SP_LOAD16(ring_valid + b * SP_LANES) > 0.5f;
        for (int slot = 0; slot < 2; ++slot) {
            int16 ok = rvalid & (cnt > slot);
            if (!SP_ANY16(ok)) continue;
            int16 ka = slot ? k2 : k1;
            float16 s0 = slot ? sa2 : sa1, s1 = slot ? sb2 : sb1;
            float16 lam = s0 / (s0 - s1);
            float16 ax = slot ? a2x : a1x, ay = slot ? a2y : a1y, az = slot ? a2z : a1z;
            float16 bx = slot ? b2x : b1x, by = slot ? b2y : b1y, bz = slot ? b2z : b1z;
            float16 qx = ax + lam * (bx - ax), qy = ay + lam * (by - ay), qz = az + lam * (bz - az);
            float16 X = SP_POSE_X(T, qx, qy, qz);
            float16 Y = SP_POSE_Y(T, qx, qy, qz);
            float16 Z = SP_POSE_Z(T, qx, qy, qz);
            float16 z = SP_CAM_Z(cam, X, Y, Z);
            float16 pu, pv;
            sp_pixel16(cam, SP_CAM_X(cam, X, Y, Z), SP_CAM_Y(cam, X, Y, Z), z, &pu, &pv);
            ok &= (z > 0.0f) & sp_in_image16(cam, pu, pv);
            int16 ix, iy;
            int16 qp = sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
            if (use_occ) {
                int16 qo = occ_base + qp;
                ok &= ~(z > SP_GATHER_F16(occ, qo) + margin);
            }
            float16 val;
            if (mode == 0) {
                int16 ia = base + ka * SP_LANES + lane;
                int16 ib = base + (ka + 1 < K ? ka + 1 : 0) * SP_LANES + lane;
                float16 anx = SP_GATHER_F16(rings + 3 * NT, ia), any_ = SP_GATHER_F16(rings + 4 * NT, ia);
                float16 anz = SP_GATHER_F16(rings + 5 * NT, ia);
                float16 bnx = SP_GATHER_F16(rings + 3 * NT, ib), bny = SP_GATHER_F16(rings + 4 * NT, ib);
                float16 bnz = SP_GATHER_F16(rings + 5 * NT, ib);
                float16 mx = anx + lam * (bnx - anx), my = any_ + lam * (bny - any_), mz = anz + lam * (bnz - anz);
                float16 NX = SP_ROT_X(T, mx, my, mz);
                float16 NY = SP_ROT_Y(T, mx, my, mz);
                float16 NZ = SP_ROT_Z(T, mx, my, mz);
                float16 dx = X - ecx, dy = Y - ecy, dz = Z - ecz;
                float16 nd = NX * dx + NY * dy + NZ * dz;
                float16 dd = dx * dx + dy * dy + dz * dz;
                float16 a = nd / dd;
                NX = NX - a * dx;
                NY = NY - a * dy;
                NZ = NZ - a * dz;
                float16 nn = sqrt(NX * NX + NY * NY + NZ * NZ);
                ok &= nn > 0.0f;
                val = sp_edge_search16(X, Y, Z, NX / nn, NY / nn, NZ / nn, ok, t_max, cams, cami,
                                       sil_bits, n_cameras);
            } else {
                float16 dm = SP_GATHER_F16(dist, qp) * z / cam[27];
                val = dm < t_max ? dm / t_max : 1.0f;
            }
            total += SP_HSUM16(ok ? val : 0.0f);
            count -= SP_HSUM16(ok);
        }
    }
    out_sum[i] = total;
    out_count[i] = (float)count;
}

__kernel void edge(__global const float* restrict transforms,   /* (people, P, 13, 12) */
                   __global const float* restrict rings,        /* (6, NT) ring samples, blocked */
                   __global const int* restrict ring_seg,       /* (n_blocks,) segment of each block */
                   __global const float* restrict ring_valid,   /* (n_blocks * 16,) 1 ring, 0 padding */
                   __global const int* restrict part_block,     /* (people * 5 + 1,) block indices */
                   __global const int* restrict layer_parts,    /* (n_layer,) */
                   __global const float* restrict cams,
                   __global const int* restrict cami,
                   __global const uint* restrict sil_bits,      /* bit-packed silhouettes */
                   __global const float* restrict occ,          /* (people, n_pix) */
                   __global float* restrict out_sum,            /* (people, n_layer, C, P) */
                   __global float* restrict out_count,
                   int n_people, int n_layer, int n_particles, int n_cameras,
                   int ring_samples, int n_ring_total, int n_pix, int use_occ, float margin,
                   float t_max)
{
    int i = get_global_id(0);
    if (i >= n_people * n_layer * n_cameras * n_particles) return;
    sp_edge_item(0, i, transforms, rings, ring_seg, ring_valid, part_block, ring_samples, layer_parts,
                 cams, cami, sil_bits, occ /* unused dist */, occ, out_sum, out_count, n_layer,
                 n_particles, n_cameras, n_ring_total, n_pix, use_occ, margin, t_max);
}

__kernel void edge_dt(__global const float* restrict transforms,
                      __global const float* restrict rings,
                      __global const int* restrict ring_seg,
                      __global const float* restrict ring_valid,
                      __global const int* restrict part_block,
                      __global const int* restrict layer_parts,
                      __global const float* restrict cams,
                      __global const int* restrict cami,
                      __global const float* restrict dist,      /* (n_pix,) pixels to the boundary */
                      __global const float* restrict occ,
                      __global float* restrict out_sum,
                      __global float* restrict out_count,
                      int n_people, int n_layer, int n_particles, int n_cameras,
                      int ring_samples, int n_ring_total, int n_pix, int use_occ, float margin,
                      float t_max)
{
    int i = get_global_id(0);
    if (i >= n_people * n_layer * n_cameras * n_particles) return;
    sp_edge_item(1, i, transforms, rings, ring_seg, ring_valid, part_block, ring_samples, layer_parts,
                 cams, cami, 0 /* unused silhouettes */, dist, occ, out_sum, out_count, n_layer,
                 n_particles, n_cameras, n_ring_total, n_pix, use_occ, margin, t_max);
}
