/* Colour cue C_c (method notes, Cues).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once. One item poses every surface point of part layer_parts[l]
 * and samples it in every camera.
 *
 * A (point, camera) sample is taken when the point has a model colour (model v >= 0), faces
 * the camera (n . (X - centre) < 0), is in front of it and in its image, and (use_occ) is not
 * deeper than the person's occluder depth map there by more than `margin`.
 * Output: out_sum[i] = samples matching none of the conditions, out_count[i] = samples.
 */
#include "common.h"

__kernel void colour(__global const float* transforms,   /* (people, P, 13, 12) */
                     __global const float* grid,         /* (6, n_grid) */
                     __global const int* grid_seg,       /* (n_grid,) */
                     __global const float* grid_hsv,     /* (3, n_grid): h deg, s, v; v < 0 none */
                     __global const int* part_start,     /* (people * 5 + 1,) */
                     __global const int* layer_parts,    /* (n_layer,) */
                     __global const float* cams,
                     __global const int* cami,
                     __global const uint* pix,           /* packed HSV + silhouette per pixel */
                     __global const float* occ,          /* (people, n_pix) depth, +inf none */
                     __global float* out_sum,
                     __global float* out_count,
                     int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                     int n_pix, int use_occ, float margin,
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
    int bad = 0;
    int sampled = 0;
    for (int j = start; j < end; ++j) {
        float mv = grid_hsv[2 * n_grid + j];
        if (!(mv >= 0.0f)) continue;
        float mh = grid_hsv[j], ms = grid_hsv[n_grid + j];
        __global const float* T = Tp + grid_seg[j] * SP_TRANSFORM_STRIDE;
        float px = grid[j], py = grid[n_grid + j], pz = grid[2 * n_grid + j];
        float nx = grid[3 * n_grid + j], ny = grid[4 * n_grid + j], nz = grid[5 * n_grid + j];
        float X = SP_POSE_X(T, px, py, pz);
        float Y = SP_POSE_Y(T, px, py, pz);
        float Z = SP_POSE_Z(T, px, py, pz);
        float NX = SP_ROT_X(T, nx, ny, nz);
        float NY = SP_ROT_Y(T, nx, ny, nz);
        float NZ = SP_ROT_Z(T, nx, ny, nz);
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            float dx = X - cam[22];
            float dy = Y - cam[23];
            float dz = Z - cam[24];
            float nd = NX * dx + NY * dy + NZ * dz;
            if (!(nd < 0.0f)) continue;
            int ix, iy;
            float zc;
            if (!sp_project(cam, X, Y, Z, &ix, &iy, &zc)) continue;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            int q = ci[2] + iy * ci[0] + ix;
            if (use_occ && zc > occp[q] + margin) continue;
            uint w = pix[q];
            float h = (float)(w & 255u) * SP_HUE_SCALE;
            float s = (float)((w >> 8) & 255u) / 255.0f;
            float v = (float)((w >> 16) & 255u) / 255.0f;
            sampled += 1;
            bad += 1 - sp_colour_match(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed);
        }
    }
    out_sum[i] = (float)bad;
    out_count[i] = (float)sampled;
}
