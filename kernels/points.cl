/* Point cues: silhouette overlap C_o and colour C_c (method notes, Cues), from one source.
 *
 * Launch geometry: 1D. global = n_people * n_layer * n_particles rounded up to a multiple of
 * the local size (16-64); work item i = (person * n_layer + l) * n_particles + particle, items
 * past the end return at once. One item poses every surface point of part layer_parts[l] of
 * that person under that particle's transforms, 16 points at a time (points16.h), and views
 * them from every camera.
 *
 * Specialised by build options, one program per option set (the host builds each once per
 * context): -DSP_OVERLAP=1 -DSP_COLOUR=0 is the kernel `overlap`, -DSP_OVERLAP=0 -DSP_COLOUR=1
 * `colour`, both 1 `overlap_colour` (both cues from one pose and one projection per (point,
 * camera)). Every variant takes the same arguments; those of a cue it does not compute are
 * not read (the host binds placeholders) and its outputs are not written. The body layout
 * (parts and segments per person) comes from the host as the arguments n_parts, n_segments.
 *
 * Overlap: per camera a point is skipped when |n . v| < k_contour (v the unit view direction;
 * tested as (n.d)^2 < k^2 (d.d) with d = X - camera centre), when behind the camera or outside
 * the image. A point tested in at least one camera counts; it is outside when outside the
 * silhouette in any camera where it was tested (bit-packed silhouettes: a 40 KB-per-camera
 * table that stays in cache). out_osum[i] = points outside, out_ocount[i] = points counted.
 *
 * Colour: a (point, camera) sample is taken when the point has a model colour (model v >= 0),
 * faces the camera (n . (X - centre) < 0), is in front of it and in its image, (use_occ) is not
 * deeper than the person's occluder depth map there by more than `margin`, and (use_body) is
 * not hidden by another of the person's own parts (body map, sp_body_hides16). A packed pixel
 * is gathered only where a sample is taken (other lanes read pixel 0). out_csum[i] = samples
 * matching none of the conditions, out_ccount[i] = samples. (Gathering packed pixels for every
 * counted point instead, one gather serving both cues, was measured slower here than the two
 * cues apart.) Outputs are float32; the fused variant's equal the single ones' exactly.
 */
#if !defined(SP_OVERLAP) || !defined(SP_COLOUR) || !(SP_OVERLAP || SP_COLOUR)
#error "points.cl: build with -DSP_OVERLAP=0|1 -DSP_COLOUR=0|1, at least one 1"
#endif
#if SP_OVERLAP && SP_COLOUR
#define SP_POINTS_KERNEL overlap_colour
#elif SP_OVERLAP
#define SP_POINTS_KERNEL overlap
#else
#define SP_POINTS_KERNEL colour
#endif

#include "common.h"
#include "vec16.h"
#include "points16.h"

__kernel void SP_POINTS_KERNEL(
    __global const float* restrict transforms,   /* (people, P, n_segments, 12) */
    __global const float* restrict grid,         /* (6, n_grid) px py pz nx ny nz */
    __global const int* restrict block_seg,      /* (n_grid / 16,) segment of each block */
    __global const float* restrict valid,        /* (n_grid,) 1 point, 0 padding */
    __global const float* restrict grid_hsv,     /* (3, n_grid): h deg, s, v; v < 0 none (colour) */
    __global const int* restrict part_start,     /* (people * n_parts + 1,) multiples of 16 */
    __global const int* restrict layer_parts,    /* (n_layer,) part indices */
    __global const float* restrict cams,         /* (C, SP_CAM_STRIDE) */
    __global const int* restrict cami,           /* (C, SP_CAMI_STRIDE) */
    __global const uint* restrict sil_bits,      /* bit-packed silhouettes (overlap) */
    __global const uint* restrict pix,           /* packed HSV + silhouette per pixel (colour) */
    __global const float* restrict occ,          /* (people, n_pix) depth, +inf none (colour) */
    __global const uint* restrict body,          /* (people, n_pix) body-map words (colour) */
    __global float* restrict out_osum,           /* (people, n_layer, P) overlap */
    __global float* restrict out_ocount,
    __global float* restrict out_csum,           /* (people, n_layer, P) colour */
    __global float* restrict out_ccount,
    int n_people, int n_layer, int n_particles, int n_parts, int n_segments, int n_cameras,
    int n_grid, int n_pix, int use_occ, int use_body, float margin, float kc2,
    float k_black, float k_colour, float k_hue, float k_sat, int printed)
{
    SP_POINT_ITEM();
#if SP_OVERLAP
    int16 outside = 0, counted = 0;
#endif
#if SP_COLOUR
    int occ_base = use_occ ? person * n_pix : 0;
    int body_base = use_body ? person * n_pix : 0;
    int16 bad = 0, sampled = 0;
#endif
    for (int j = start; j < end; j += SP_LANES) {
#if SP_COLOUR
        float16 mh = SP_LOAD16(grid_hsv + j), ms = SP_LOAD16(grid_hsv + n_grid + j);
        float16 mv = SP_LOAD16(grid_hsv + 2 * n_grid + j);
#if !SP_OVERLAP
        if (!SP_ANY16(mv >= 0.0f)) continue; /* no model colour in this block */
#endif
#endif
        __global const float* T = Tp + block_seg[j / SP_LANES] * SP_TRANSFORM_STRIDE;
        SP_POSE_BLOCK16(grid, n_grid, valid, T, j)
#if SP_COLOUR
        int16 has_colour = okp & (mv >= 0.0f);
#endif
#if SP_OVERLAP
        int16 tested = 0, out = 0;
#endif
        for (int c = 0; c < n_cameras; ++c) {
            __global const float* cam = cams + c * SP_CAM_STRIDE;
            __global const int* ci = cami + c * SP_CAMI_STRIDE;
            float16 nd, dd, z, pu, pv;
            int16 ok = okp & sp_view16(cam, X, Y, Z, NX, NY, NZ, &nd, &dd, &z, &pu, &pv);
#if SP_OVERLAP
            int16 want_o = ok & ~(nd * nd < kc2 * dd);
#endif
#if SP_COLOUR
            int16 want_c = ok & has_colour & (nd < 0.0f);
#if !SP_OVERLAP
            ok = want_c; /* only colour samples are looked up */
            if (!SP_ANY16(ok)) continue; /* no sample in this block and camera */
#endif
#endif
            int16 ix, iy;
            int16 q = sp_pixel_index16(ci, ok, pu, pv, &ix, &iy);
#if SP_COLOUR
            if (use_occ && SP_ANY16(want_c)) { /* depth looked up where a sample is wanted */
                int16 qo = occ_base + (want_c ? q : 0);
                want_c &= ~(z > SP_GATHER_F16(occ, qo) + margin);
            }
            if (use_body && SP_ANY16(want_c)) {
                int16 qb = body_base + (want_c ? q : 0);
                want_c &= ~sp_body_hides16(SP_GATHER_U16(body, qb), part, z, margin);
            }
#endif
#if SP_OVERLAP
            tested |= want_o;
            out |= want_o & (sp_sil_bit16(sil_bits, ci, ix, iy) == 0);
#endif
#if SP_COLOUR
            if (!SP_ANY16(want_c)) continue; /* no colour sample in this block and camera */
            int16 qc = want_c ? q : 0;
            float16 h, s, v;
            sp_unpack16(SP_GATHER_U16(pix, qc), &h, &s, &v);
            int16 match = sp_colour_match16(h, s, v, mh, ms, mv, k_black, k_colour, k_hue, k_sat, printed);
            sampled -= want_c;  /* masks are -1 where true */
            bad -= want_c & ~match;
#endif
        }
#if SP_OVERLAP
        counted -= tested;
        outside -= out;
#endif
    }
#if SP_OVERLAP
    out_osum[i] = (float)SP_HSUM16(outside);
    out_ocount[i] = (float)SP_HSUM16(counted);
#endif
#if SP_COLOUR
    out_csum[i] = (float)SP_HSUM16(bad);
    out_ccount[i] = (float)SP_HSUM16(sampled);
#endif
}
