/* Fused overlap + colour: both cues from one pose and one gather per (point, camera).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once.
 *
 * The same rules as overlap.cl and colour.cl, on the packed pixels (silhouette in bit 31),
 * so the outputs equal theirs exactly: out_osum/out_ocount are overlap's, out_csum/out_ccount
 * colour's.
 */
#include "common.h"

__kernel void overlap_colour(__global const float* transforms,
                             __global const float* grid,
                             __global const int* grid_seg,
                             __global const float* grid_hsv,
                             __global const int* part_start,
                             __global const int* layer_parts,
                             __global const float* cams,
                             __global const int* cami,
                             __global const uint* pix,
                             __global const float* occ,
                             __global float* out_osum,
                             __global float* out_ocount,
                             __global float* out_csum,
                             __global float* out_ccount,
                             int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                             int n_pix, int use_occ, float margin, float kc2,
                             float k_black, float k_colour, float k_hue, float k_sat, int printed)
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
    __global const float* occp = occ + person * n_pix;
    int outside = 0, counted = 0, bad = 0, sampled = 0;
    for (int j = start; j < end; ++j) {
        float mh = grid_hsv[j], ms = grid_hsv[n_grid + j], mv = grid_hsv[2 * n_grid + j];
        int has_colour = mv >= 0.0f;
        __global const float* T = Tp + grid_seg[j] * SP_TRANSFORM_STRIDE;
        float px = grid[j], py = grid[n_grid + j], pz = grid[2 * n_grid + j];
        float nx = grid[3 * n_grid + j], ny = grid[4 * n_grid + j], nz = grid[5 * n_grid + j];
        float X = SP_POSE_X(T, px, py, pz);
        float Y = SP_POSE_Y(T, px, py, pz);
        float Z = SP_POSE_Z(T, px, py, pz);
        float NX = SP_ROT_X(T, nx, ny, nz);
        float NY = SP_ROT_Y(T, nx, ny, nz);
        float NZ = SP_ROT_Z(T, nx, ny, nz);
        int tested = 0, out = 0;
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            float dx = X - cam[22];
            float dy = Y - cam[23];
            float dz = Z - cam[24];
            float nd = NX * dx + NY * dy + NZ * dz;
            float dd = dx * dx + dy * dy + dz * dz;
            int want_o = !(nd * nd < kc2 * dd);
            int want_c = has_colour && nd < 0.0f;
            if (!want_o && !want_c) continue;
            int ix, iy;
            float zc;
            if (!sp_project(cam, X, Y, Z, &ix, &iy, &zc)) continue;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            int q = ci[2] + iy * ci[0] + ix;
            uint w = pix[q];
            if (want_o) {
                tested = 1;
                out = (w >> 31) ? out : 1;
            }
            if (want_c && !(use_occ && zc > occp[q] + margin)) {
                float h = (float)(w & 255u) * SP_HUE_SCALE;
                float s = (float)((w >> 8) & 255u) / 255.0f;
                float v = (float)((w >> 16) & 255u) / 255.0f;
                sampled += 1;
                bad += 1 - sp_colour_match(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed);
            }
        }
        counted += tested;
        outside += out;
    }
    out_osum[i] = (float)outside;
    out_ocount[i] = (float)counted;
    out_csum[i] = (float)bad;
    out_ccount[i] = (float)sampled;
}
