/* Edge cues C_e (method notes, Cues): `edge` (the paper's multi-view line search) and
 * `edge_dt` (distance to the silhouette boundary from a per-frame distance transform).
 *
 * Launch geometry (both kernels): 1D. global = n_people * n_layer * n_cameras * n_particles
 * rounded up to a multiple of the local size (16-64); work item
 * i = ((person * n_layer + l) * n_cameras + c) * n_particles + particle, items past the end
 * return at once. One item extracts the occluding contour of part layer_parts[l] in view c
 * from the part's contour rings (contour.h) and scores every contour point that is in front
 * of camera c, in its image and (use_occ) not deeper than the person's occluder depth map
 * there by more than `margin`.
 * Output: out_sum[i] = sum over those points of min(|t|, t_max) / t_max, out_count[i] = their
 * number (float32); the host sums both over cameras.
 */
#include "common.h"
#include "contour.h"

/* mode 0: multi-view line search; mode 1: distance transform. Inlined into both kernels. */
inline void sp_edge_item(int mode, int i,
                         __global const float* transforms, __global const float* rings,
                         __global const int* ring_seg, __global const int* part_ring_start,
                         int ring_samples, __global const int* layer_parts,
                         __global const float* cams, __global const int* cami,
                         __global const uint* sil_bits, __global const float* dist,
                         __global const float* occ, __global float* out_sum,
                         __global float* out_count, int n_layer, int n_particles,
                         int n_cameras, int n_ring_total, int n_pix, int use_occ, float margin,
                         float t_max)
{
    int p = i % n_particles;
    int r1 = i / n_particles;
    int c = r1 % n_cameras;
    int r2 = r1 / n_cameras;
    int l = r2 % n_layer;
    int person = r2 / n_layer;
    int part = layer_parts[l];
    int rs = part_ring_start[person * 5 + part];
    int re = part_ring_start[person * 5 + part + 1];
    __global const float* Tp = transforms + (person * n_particles + p) * (SP_SEGMENTS * SP_TRANSFORM_STRIDE);
    __global const float* cam = cams + c * SP_CAM_STRIDE;
    __global const int* ci = cami + c * SP_CAMI_STRIDE;
    __global const float* occp = occ + person * n_pix;
    float ecx = cam[22], ecy = cam[23], ecz = cam[24];
    const int K = ring_samples;
    const int NT = n_ring_total;
    float total = 0.0f;
    int count = 0;
    for (int r = rs; r < re; ++r) {
        __global const float* T = Tp + ring_seg[r] * SP_TRANSFORM_STRIDE;
        float ox = ecx - T[9], oy = ecy - T[10], oz = ecz - T[11];
        float ex = SP_INV_X(T, ox, oy, oz);
        float ey = SP_INV_Y(T, ox, oy, oz);
        float ez = SP_INV_Z(T, ox, oy, oz);
        int b = r * K;
        float ax = rings[b], ay = rings[NT + b], az = rings[2 * NT + b];
        float nax = rings[3 * NT + b], nay = rings[4 * NT + b], naz = rings[5 * NT + b];
        float sa = nax * (ax - ex) + nay * (ay - ey) + naz * (az - ez);
        for (int k = 1; k <= K; ++k) {
            int q = b + (k < K ? k : 0);
            float bx = rings[q], by = rings[NT + q], bz = rings[2 * NT + q];
            float bnx = rings[3 * NT + q], bny = rings[4 * NT + q], bnz = rings[5 * NT + q];
            float sb = bnx * (bx - ex) + bny * (by - ey) + bnz * (bz - ez);
            if ((sa < 0.0f) != (sb < 0.0f)) {
                float lam = sa / (sa - sb);
                float qx = ax + lam * (bx - ax), qy = ay + lam * (by - ay), qz = az + lam * (bz - az);
                float mx = nax + lam * (bnx - nax), my = nay + lam * (bny - nay), mz = naz + lam * (bnz - naz);
                float X = SP_POSE_X(T, qx, qy, qz);
                float Y = SP_POSE_Y(T, qx, qy, qz);
                float Z = SP_POSE_Z(T, qx, qy, qz);
                int ix, iy;
                float zc;
                int take = sp_project(cam, X, Y, Z, &ix, &iy, &zc);
                int qp = take ? ci[2] + iy * ci[0] + ix : 0;
                take = take && !(use_occ && zc > occp[qp] + margin);
                if (take) {
                    float val = 1.0f;
                    if (mode == 0) {
                        float NX = SP_ROT_X(T, mx, my, mz);
                        float NY = SP_ROT_Y(T, mx, my, mz);
                        float NZ = SP_ROT_Z(T, mx, my, mz);
                        float dx = X - ecx, dy = Y - ecy, dz = Z - ecz;
                        float nd = NX * dx + NY * dy + NZ * dz;
                        float dd = dx * dx + dy * dy + dz * dz;
                        float a = nd / dd;
                        NX = NX - a * dx;
                        NY = NY - a * dy;
                        NZ = NZ - a * dz;
                        float nn = sqrt(NX * NX + NY * NY + NZ * NZ);
                        take = nn > 0.0f;
                        if (take)
                            val = sp_edge_search(X, Y, Z, NX / nn, NY / nn, NZ / nn, t_max, cams,
                                                 cami, sil_bits, n_cameras);
                    } else {
                        float dm = dist[qp] * zc / cam[27];
                        val = dm < t_max ? dm / t_max : 1.0f;
                    }
                    if (take) {
                        total += val;
                        count += 1;
                    }
                }
            }
            ax = bx; ay = by; az = bz;
            nax = bnx; nay = bny; naz = bnz;
            sa = sb;
        }
    }
    out_sum[i] = total;
    out_count[i] = (float)count;
}

__kernel void edge(__global const float* transforms,      /* (people, P, 13, 12) */
                   __global const float* rings,           /* (6, n_ring_total) ring samples */
                   __global const int* ring_seg,          /* (n_rings,) segment of each ring */
                   __global const int* part_ring_start,   /* (people * 5 + 1,) ring indices */
                   __global const int* layer_parts,       /* (n_layer,) */
                   __global const float* cams,
                   __global const int* cami,
                   __global const uint* sil_bits,         /* bit-packed silhouettes */
                   __global const float* occ,             /* (people, n_pix) */
                   __global float* out_sum,               /* (people, n_layer, C, P) */
                   __global float* out_count,
                   int n_people, int n_layer, int n_particles, int n_cameras,
                   int ring_samples, int n_ring_total, int n_pix, int use_occ, float margin,
                   float t_max)
{
    int i = get_global_id(0);
    if (i >= n_people * n_layer * n_cameras * n_particles) return;
    sp_edge_item(0, i, transforms, rings, ring_seg, part_ring_start, ring_samples, layer_parts,
                 cams, cami, sil_bits, occ /* unused dist */, occ, out_sum, out_count, n_layer,
                 n_particles, n_cameras, n_ring_total, n_pix, use_occ, margin, t_max);
}

__kernel void edge_dt(__global const float* transforms,
                      __global const float* rings,
                      __global const int* ring_seg,
                      __global const int* part_ring_start,
                      __global const int* layer_parts,
                      __global const float* cams,
                      __global const int* cami,
                      __global const float* dist,        /* (n_pix,) pixels to the boundary */
                      __global const float* occ,
                      __global float* out_sum,
                      __global float* out_count,
                      int n_people, int n_layer, int n_particles, int n_cameras,
                      int ring_samples, int n_ring_total, int n_pix, int use_occ, float margin,
                      float t_max)
{
    int i = get_global_id(0);
    if (i >= n_people * n_layer * n_cameras * n_particles) return;
    sp_edge_item(1, i, transforms, rings, ring_seg, part_ring_start, ring_samples, layer_parts,
                 cams, cami, 0 /* unused silhouettes */, dist, occ, out_sum, out_count, n_layer,
                 n_particles, n_cameras, n_ring_total, n_pix, use_occ, margin, t_max);
}
