/* Edge cues C_e (method notes, Cues): `edge` (the paper's multi-view line search) and
 * `edge_dt` (distance to the silhouette boundary from a per-frame distance transform).
 *
 * Launch geometry (both kernels): 1D. global = n_people * n_layer * n_cameras * n_particles
 * rounded up to a multiple of the local size (16-64); work item
 * i = ((person * n_layer + l) * n_cameras + c) * n_particles + particle, items past the end
 * return at once. One item solves the contour rings of part layer_parts[l] for view c, 16
 * rings at a time (contour.h: two contour points per ring, in closed form), and scores every
 * contour point that is in front of camera c, in its image, (use_occ) not deeper than the
 * person's occluder depth map there by more than `margin` and (use_body) not hidden by another
 * of the person's own parts (body map, sp_body_hides16): edge_dt with
 * one distance-transform lookup per point, 16 at a time; edge by queueing the points
 * (private, SP_QUEUE), setting their walks up 16 at a time and walking them in 16 lanes that
 * each take a new point when their walk ends (contour.h, sp_walks).
 * Output: out_sum[i] = sum over those points of min(|t|, t_max) / t_max, out_count[i] = their
 * number (float32); the host sums both over cameras.
 */
#include "common.h"
#include "vec16.h"
#include "contour.h"

#define SP_QUEUE 32 /* capacity of an item's contour-point queue (a power of two) */

/* Push the queue's first 16 points (or its `n` < 16 last) as one batch of walks. */
inline void sp_queue_push(sp_walks* walks, float* queue, int* head, int* queued, float t_max,
                          __global const float* cams, __global const int* cami, __global const uint* sil_bits,
                          int n_cameras)
{
    float16 st[6];
    float* sf = (float*)st;
    int n = *queued < SP_LANES ? *queued : SP_LANES;
    for (int l = 0; l < SP_LANES; ++l) {
        int h = (*head + (l < n ? l : 0)) & (SP_QUEUE - 1);
        for (int r = 0; r < 6; ++r) sf[r * SP_LANES + l] = queue[r * SP_QUEUE + h];
    }
    *head += n;
    *queued -= n;
    int16 live = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15) < n;
    sp_walks_push(walks, st[0], st[1], st[2], st[3], st[4], st[5], live, t_max, cams, cami, sil_bits, n_cameras);
}

/* mode 0: multi-view line search; mode 1: distance transform. Inlined into both kernels. */
inline void sp_edge_item(int mode, int i,
                         __global const float* transforms, __global const float* rings,
                         __global const int* ring_seg, __global const float* ring_valid,
                         __global const int* part_block, __global const int* layer_parts,
                         __global const float* cams, __global const int* cami,
                         __global const uint* sil_bits, __global const float* dist,
                         __global const float* occ, __global const uint* body, __global float* out_sum,
                         __global float* out_count, int n_layer, int n_particles, int n_parts,
                         int n_segments, int n_cameras, int NT, int n_pix, int use_occ, int use_body,
                         float margin, float t_max)
{
    int p = i % n_particles;
    int r1 = i / n_particles;
    int c = r1 % n_cameras;
    int r2 = r1 / n_cameras;
    int l = r2 % n_layer;
    int person = r2 / n_layer;
    int part = layer_parts[l];
    int b0 = part_block[person * n_parts + part];
    int b1 = part_block[person * n_parts + part + 1];
    __global const float* Tp = SP_PARTICLE_TRANSFORMS(transforms, person, n_particles, p, n_segments);
    __global const float* cam = cams + c * SP_CAM_STRIDE;
    __global const int* ci = cami + c * SP_CAMI_STRIDE;
    int occ_base = use_occ ? person * n_pix : 0;
    int body_base = use_body ? person * n_pix : 0;
    float ecx = cam[22], ecy = cam[23], ecz = cam[24];
    float total = 0.0f;
    int count = 0;
    /* edge search: the walks and a ring queue of contour points (X, Y, Z, unit normal) */
    sp_walks walks;
    float queue[6 * SP_QUEUE];
    int head = 0, tail = 0, queued = 0;
    if (mode == 0) sp_walks_init(&walks, n_cameras);
    for (int b = b0; b < b1; ++b) {
        __global const float* T = Tp + ring_seg[b] * SP_TRANSFORM_STRIDE;
        float ox = ecx - T[9], oy = ecy - T[10], oz = ecz - T[11];
        int base = b * SP_LANES;
        float16 cs0, sn0, cs1, sn1;
        int16 two = sp_ring_solve16(rings, NT, base, ring_valid, SP_INV_X(T, ox, oy, oz), SP_INV_Y(T, ox, oy, oz),
                                    SP_INV_Z(T, ox, oy, oz), &cs0, &sn0, &cs1, &sn1);
        if (!SP_ANY16(two)) continue; /* every ring of the block seen end-on (or padding) */
        for (int slot = 0; slot < 2; ++slot) {
            float16 cs = slot ? cs1 : cs0, sn = slot ? sn1 : sn0;
            float16 qx = SP_RING_AT(rings, NT, base, 0, cs, sn);
            float16 qy = SP_RING_AT(rings, NT, base, 1, cs, sn);
            float16 qz = SP_RING_AT(rings, NT, base, 2, cs, sn);
            float16 X = SP_POSE_X(T, qx, qy, qz);
            float16 Y = SP_POSE_Y(T, qx, qy, qz);
            float16 Z = SP_POSE_Z(T, qx, qy, qz);
            float16 z = SP_CAM_Z(cam, X, Y, Z);
            float16 pu, pv;
            sp_pixel16(cam, SP_CAM_X(cam, X, Y, Z), SP_CAM_Y(cam, X, Y, Z), z, &pu, &pv);
            int16 ok = two & (z > 0.0f) & sp_in_image16(cam, pu, pv);
            int16 ix, iy;
            int16 qp = sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
            if (use_occ) {
                int16 qo = occ_base + qp;
                ok &= ~(z > SP_GATHER_F16(occ, qo) + margin);
            }
            if (use_body) {
                int16 qb = body_base + qp;
                ok &= ~sp_body_hides16(SP_GATHER_U16(body, qb), part, z, margin);
            }
            if (!SP_ANY16(ok)) continue;
            if (mode == 0) {
                float16 mx = SP_RING_AT(rings, NT, base, 9, cs, sn);
                float16 my = SP_RING_AT(rings, NT, base, 10, cs, sn);
                float16 mz = SP_RING_AT(rings, NT, base, 11, cs, sn);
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
                /* the scored contour points join a private queue, which is set up for walking
                 * 16 at a time (padding rings, rings seen end-on and points out of view take no
                 * walking lanes) */
                float16 src[6] = {X, Y, Z, NX / nn, NY / nn, NZ / nn};
                int16 okv = ok;
                const float* fs = (const float*)src;
                const int* fo = (const int*)&okv;
                for (int k = 0; k < SP_LANES; ++k) {
                    if (!fo[k]) continue;
                    for (int r = 0; r < 6; ++r) queue[r * SP_QUEUE + (tail & (SP_QUEUE - 1))] = fs[r * SP_LANES + k];
                    ++tail;
                    ++queued;
                }
                while (queued >= SP_LANES)
                    sp_queue_push(&walks, queue, &head, &queued, t_max, cams, cami, sil_bits, n_cameras);
            } else {
                float16 dm = SP_GATHER_F16(dist, qp) * z / cam[27];
                float16 val = dm < t_max ? dm / t_max : 1.0f;
                total += SP_HSUM16(ok ? val : 0.0f);
                count -= SP_HSUM16(ok);
            }
        }
    }
    if (mode == 0) { /* the last points, then every walk to its end */
        if (queued > 0) sp_queue_push(&walks, queue, &head, &queued, t_max, cams, cami, sil_bits, n_cameras);
        sp_walks_finish(&walks, cams, cami, sil_bits, n_cameras);
        total += walks.total;
        count += walks.count;
    }
    out_sum[i] = total;
    out_count[i] = (float)count;
}

/* The two kernels differ only in their per-frame image: edge walks the bit-packed
 * silhouettes, edge_dt looks the distance transform up (`dist`, (n_pix,) pixels to the
 * boundary). Arguments:
 *   transforms   (people, P, n_segments, 12)
 *   rings        (21, NT) ring coefficients, blocked (NT = n_ring_total)
 *   ring_seg     (n_blocks,) segment of each block
 *   ring_valid   (n_blocks * 16,) 1 ring, 0 padding
 *   part_block   (people * n_parts + 1,) block indices
 *   layer_parts  (n_layer,)
 *   cams, cami   camera records
 *   occ, body    (people, n_pix) occluder depth and body-map words
 *   out_sum, out_count (people, n_layer, C, P) */
#define SP_EDGE_KERNEL(name, mode, image_type, image, sil_arg, dist_arg)                          \
    __kernel void name(__global const float* restrict transforms, __global const float* restrict rings, \
                       __global const int* restrict ring_seg, __global const float* restrict ring_valid, \
                       __global const int* restrict part_block, __global const int* restrict layer_parts, \
                       __global const float* restrict cams, __global const int* restrict cami,          \
                       __global const image_type* restrict image, __global const float* restrict occ,   \
                       __global const uint* restrict body, __global float* restrict out_sum,             \
                       __global float* restrict out_count, int n_people, int n_layer, int n_particles,   \
                       int n_parts, int n_segments, int n_cameras, int n_ring_total, int n_pix,          \
                       int use_occ, int use_body, float margin, float t_max)                             \
    {                                                                                              \
        int i = get_global_id(0);                                                                  \
        if (i >= n_people * n_layer * n_cameras * n_particles) return;                             \
        sp_edge_item(mode, i, transforms, rings, ring_seg, ring_valid, part_block, layer_parts, cams, cami, \
                     sil_arg, dist_arg, occ, body, out_sum, out_count, n_layer, n_particles, n_parts,     \
                     n_segments, n_cameras, n_ring_total, n_pix, use_occ, use_body, margin, t_max);       \
    }

SP_EDGE_KERNEL(edge, 0, uint, sil_bits, sil_bits, occ /* unused dist */)
SP_EDGE_KERNEL(edge_dt, 1, float, dist, 0 /* unused silhouettes */, dist)
