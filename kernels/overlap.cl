/* Silhouette overlap cue C_o (method notes, Cues).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once. One item poses every surface point of part layer_parts[l] of
 * that person under that particle's transforms and tests it in every camera.
 *
 * Per camera a point is skipped when |n . v| < k_contour (v the unit view direction; tested
 * as (n.d)^2 < k^2 (d.d) with d = X - camera centre), when behind the camera or outside the
 * image. A point tested in at least one camera counts; it is outside when outside the
 * silhouette in any camera where it was tested.
 * Output: out_sum[i] = points outside, out_count[i] = points counted (float32).
 */
#include "common.h"

__kernel void overlap(__global const float* transforms,   /* (people, P, 13, 12) */
                      __global const float* grid,         /* (6, n_grid): px py pz nx ny nz */
                      __global const int* grid_seg,       /* (n_grid,) segment 0..12 */
                      __global const int* part_start,     /* (people * 5 + 1,) */
                      __global const int* layer_parts,    /* (n_layer,) part indices */
                      __global const float* cams,         /* (C, SP_CAM_STRIDE) */
                      __global const int* cami,           /* (C, SP_CAMI_STRIDE) */
                      __global const uint* sil_bits,      /* bit-packed silhouettes */
                      __global float* out_sum,            /* (people, n_layer, P) */
                      __global float* out_count,          /* (people, n_layer, P) */
                      int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                      float kc2)
{
    int i = get_global_id(0);
    if (i >= n_people * n_layer * n_particles) return;
    int p = i % n_particles;
    int pl = i / n_particles;
    int l = pl % n_layer;
    int person = pl / n_layer;
    int part = layer_parts[l];
    int start = part_start[person * 5 + part];
    int end = part_start[person * 5 + part + 1];
    __global const float* Tp = transforms + (person * n_particles + p) * (SP_SEGMENTS * SP_TRANSFORM_STRIDE);
    int outside = 0;
    int counted = 0;
    for (int j = start; j < end; ++j) {
        __global const float* T = Tp + grid_seg[j] * SP_TRANSFORM_STRIDE;
        float px = grid[j], py = grid[n_grid + j], pz = grid[2 * n_grid + j];
        float nx = grid[3 * n_grid + j], ny = grid[4 * n_grid + j], nz = grid[5 * n_grid + j];
        float X = SP_POSE_X(T, px, py, pz);
        float Y = SP_POSE_Y(T, px, py, pz);
        float Z = SP_POSE_Z(T, px, py, pz);
        float NX = SP_ROT_X(T, nx, ny, nz);
        float NY = SP_ROT_Y(T, nx, ny, nz);
        float NZ = SP_ROT_Z(T, nx, ny, nz);
        int tested = 0;
        int out = 0;
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            float dx = X - cam[22];
            float dy = Y - cam[23];
            float dz = Z - cam[24];
            float nd = NX * dx + NY * dy + NZ * dz;
            float dd = dx * dx + dy * dy + dz * dz;
            if (nd * nd < kc2 * dd) continue;
            int ix, iy;
            float zc;
            if (!sp_project(cam, X, Y, Z, &ix, &iy, &zc)) continue;
            tested = 1;
            if (!sp_sil_bit(sil_bits, cami + c * SP_CAMI_STRIDE, ix, iy)) {
                out = 1;
                break; /* outside in one camera: outside */
            }
        }
        counted += tested;
        outside += out;
    }
    out_sum[i] = (float)outside;
    out_count[i] = (float)counted;
}
