/* Colour cue C_c (method notes, Cues).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once. One item poses every surface point of part layer_parts[l],
 * 16 at a time, and samples them in every camera.
 *
 * A (point, camera) sample is taken when the point has a model colour (model v >= 0), faces
 * the camera (n . (X - centre) < 0), is in front of it and in its image, (use_occ) is not
 * deeper than the person's occluder depth map there by more than `margin`, and (use_body) is
 * not hidden by another of the person's own parts (body map, sp_body_hides16).
 * Output: out_sum[i] = samples matching none of the conditions, out_count[i] = samples.
 */
#include "common.h"
#include "vec16.h"
#include "points16.h"

__kernel void colour(__global const float* restrict transforms,   /* (people, P, 13, 12) */
                     __global const float* restrict grid,         /* (6, n_grid) */
                     __global const int* restrict block_seg,      /* (n_grid / 16,) */
                     __global const float* restrict valid,        /* (n_grid,) */
                     __global const float* restrict grid_hsv,     /* (3, n_grid): h deg, s, v; v < 0 none */
                     __global const int* restrict part_start,     /* (people * 5 + 1,) */
                     __global const int* restrict layer_parts,    /* (n_layer,) */
                     __global const float* restrict cams,
                     __global const int* restrict cami,
                     __global const uint* restrict pix,           /* packed HSV + silhouette per pixel */
                     __global const float* restrict occ,          /* (people, n_pix) depth, +inf none */
                     __global const uint* restrict body,          /* (people, n_pix) body-map words */
                     __global float* restrict out_sum,
                     __global float* restrict out_count,
                     int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                     int n_pix, int use_occ, int use_body, float margin,
                     float k_black, float k_colour, float k_hue, float k_sat, int printed)
{
    SP_POINT_ITEM();
    int occ_base = use_occ ? person * n_pix : 0;
    int body_base = use_body ? person * n_pix : 0;
    int16 bad = 0, sampled = 0;
    for (int j = start; j < end; j += SP_LANES) {
        float16 mh = SP_LOAD16(grid_hsv + j), ms = SP_LOAD16(grid_hsv + n_grid + j);
        float16 mv = SP_LOAD16(grid_hsv + 2 * n_grid + j);
        if (!SP_ANY16(mv >= 0.0f)) continue;
        __global const float* T = Tp + block_seg[j / SP_LANES] * SP_TRANSFORM_STRIDE;
        SP_POSE_BLOCK16(grid, n_grid, valid, T, j)
        okp &= mv >= 0.0f;
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            float16 nd, dd, z, pu, pv;
            int16 ok = okp & sp_view16(cam, X, Y, Z, NX, NY, NZ, &nd, &dd, &z, &pu, &pv) & (nd < 0.0f);
            int16 ix, iy;
            int16 q = sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
            if (!SP_ANY16(ok)) continue; /* no sample in this block and camera */
            if (use_occ) {
                int16 qo = occ_base + q;  /* q is 0 where !ok */
                ok &= ~(z > SP_GATHER_F16(occ, qo) + margin);
            }
            if (use_body) {
                int16 qb = body_base + q;
                ok &= ~sp_body_hides16(SP_GATHER_U16(body, qb), part, z, margin);
            }
            float16 h, s, v;
            sp_unpack16(SP_GATHER_U16(pix, q), &h, &s, &v);
            int16 match = sp_colour_match16(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed);
            sampled -= ok;
            bad -= ok & ~match;
        }
    }
    out_sum[i] = (float)SP_HSUM16(bad);
    out_count[i] = (float)SP_HSUM16(sampled);
}
