/* Silhouette overlap cue C_o (method notes, Cues).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once. One item poses every surface point of part layer_parts[l] of
 * that person under that particle's transforms, 16 points at a time (points16.h), and tests
 * them in every camera.
 *
 * Per camera a point is skipped when |n . v| < k_contour (v the unit view direction; tested
 * as (n.d)^2 < k^2 (d.d) with d = X - camera centre), when behind the camera or outside the
 * image. A point tested in at least one camera counts; it is outside when outside the
 * silhouette in any camera where it was tested.
 * Output: out_sum[i] = points outside, out_count[i] = points counted (float32).
 */
#include "common.h"
#include "vec16.h"
#include "points16.h"

__kernel void overlap(__global const float* restrict transforms,   /* (people, P, 13, 12) */
                      __global const float* restrict grid,         /* (6, n_grid) px py pz nx ny nz */
                      __global const int* restrict block_seg,      /* (n_grid / 16,) segment of each block */
                      __global const float* restrict valid,        /* (n_grid,) 1 point, 0 padding */
                      __global const int* restrict part_start,     /* (people * 5 + 1,) multiples of 16 */
                      __global const int* restrict layer_parts,    /* (n_layer,) part indices */
                      __global const float* restrict cams,         /* (C, SP_CAM_STRIDE) */
                      __global const int* restrict cami,           /* (C, SP_CAMI_STRIDE) */
                      __global const uint* restrict sil_bits,      /* bit-packed silhouettes */
                      __global float* restrict out_sum,            /* (people, n_layer, P) */
                      __global float* restrict out_count,          /* (people, n_layer, P) */
                      int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                      float kc2)
{
    SP_POINT_ITEM();
    int16 outside = 0, counted = 0;
    for (int j = start; j < end; j += SP_LANES) {
        __global const float* T = Tp + block_seg[j / SP_LANES] * SP_TRANSFORM_STRIDE;
        SP_POSE_BLOCK16(grid, n_grid, valid, T, j)
        int16 tested = 0, out = 0;
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            float16 nd, dd, z, pu, pv;
            int16 ok = okp & sp_view16(cam, X, Y, Z, NX, NY, NZ, &nd, &dd, &z, &pu, &pv) & ~(nd * nd < kc2 * dd);
            int16 ix, iy;
            sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
            int16 bit = sp_sil_bit16(sil_bits, ci, ix, iy);
            tested |= ok;
            out |= ok & (bit == 0);
        }
        counted -= tested;  /* masks are -1 where true */
        outside -= out;
    }
    out_sum[i] = (float)SP_HSUM16(outside);
    out_count[i] = (float)SP_HSUM16(counted);
}
