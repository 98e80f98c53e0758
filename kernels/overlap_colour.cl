/* Fused overlap + colour: both cues from one pose and one gather per (point, camera).
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once; 16 points at a time.
 *
 * The same rules as overlap.cl and colour.cl on the same inputs (overlap reads the bit-packed
 * silhouettes, colour the packed pixels), so the outputs equal theirs exactly: out_osum/
 * out_ocount are overlap's, out_csum/out_ccount colour's. Shared per (point, camera): the pose
 * and the projection. Each cue gathers only what it needs: a silhouette bit for every counted
 * point (a 40 KB-per-camera table that stays in cache), a packed pixel only where a colour
 * sample is taken (lanes not sampled read pixel 0). Gathering packed pixels for every counted
 * point instead (one gather serving both) was measured slower here than the two kernels apart.
 */
#include "common.h"
#include "vec16.h"
#include "points16.h"

__kernel void overlap_colour(__global const float* restrict transforms,
                             __global const float* restrict grid,
                             __global const int* restrict block_seg,
                             __global const float* restrict valid,
                             __global const float* restrict grid_hsv,
                             __global const int* restrict part_start,
                             __global const int* restrict layer_parts,
                             __global const float* restrict cams,
                             __global const int* restrict cami,
                             __global const uint* restrict sil_bits,
                             __global const uint* restrict pix,
                             __global const float* restrict occ,
                             __global const uint* restrict body,
                             __global float* restrict out_osum,
                             __global float* restrict out_ocount,
                             __global float* restrict out_csum,
                             __global float* restrict out_ccount,
                             int n_people, int n_layer, int n_particles, int n_cameras, int n_grid,
                             int n_pix, int use_occ, int use_body, float margin, float kc2,
                             float k_black, float k_colour, float k_hue, float k_sat, int printed)
{
    SP_POINT_ITEM();
    int occ_base = use_occ ? person * n_pix : 0;
    int body_base = use_body ? person * n_pix : 0;
    int16 outside = 0, counted = 0, bad = 0, sampled = 0;
    for (int j = start; j < end; j += SP_LANES) {
        float16 mh = SP_LOAD16(grid_hsv + j), ms = SP_LOAD16(grid_hsv + n_grid + j);
        float16 mv = SP_LOAD16(grid_hsv + 2 * n_grid + j);
        __global const float* T = Tp + block_seg[j / SP_LANES] * SP_TRANSFORM_STRIDE;
        SP_POSE_BLOCK16(grid, n_grid, valid, T, j)
        int16 has_colour = okp & (mv >= 0.0f);
        int16 tested = 0, out = 0;
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            float16 nd, dd, z, pu, pv;
            int16 ok = okp & sp_view16(cam, X, Y, Z, NX, NY, NZ, &nd, &dd, &z, &pu, &pv);
            int16 ix, iy;
            int16 q = sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
            int16 want_o = ok & ~(nd * nd < kc2 * dd);
            int16 want_c = ok & has_colour & (nd < 0.0f);
            if (use_occ && SP_ANY16(want_c)) { /* depth looked up where a sample is wanted */
                int16 qo = occ_base + (want_c ? q : 0);
                want_c &= ~(z > SP_GATHER_F16(occ, qo) + margin);
            }
            if (use_body && SP_ANY16(want_c)) {
                int16 qb = body_base + (want_c ? q : 0);
                want_c &= ~sp_body_hides16(SP_GATHER_U16(body, qb), part, z, margin);
            }
            tested |= want_o;
            out |= want_o & (sp_sil_bit16(sil_bits, ci, ix, iy) == 0);
            if (!SP_ANY16(want_c)) continue; /* no colour sample in this block and camera */
            int16 qc = want_c ? q : 0;
            float16 h, s, v;
            sp_unpack16(SP_GATHER_U16(pix, qc), &h, &s, &v);
            int16 match = sp_colour_match16(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed);
            sampled -= want_c;
            bad -= want_c & ~match;
        }
        counted -= tested;
        outside -= out;
    }
    out_osum[i] = (float)SP_HSUM16(outside);
    out_ocount[i] = (float)SP_HSUM16(counted);
    out_csum[i] = (float)SP_HSUM16(bad);
    out_ccount[i] = (float)SP_HSUM16(sampled);
}
