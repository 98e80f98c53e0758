/* stratapose shared kernel header (OpenCL C 1.2).
 *
 * Included (textually, by the host) at the top of every .cl file. Numerics follow the
 * conventions: no contraction of a*b+c into fma, no fast-math; arithmetic is + - * / and
 * sqrt only, so the NumPy reference (engine/backends/reference/) computes the very same
 * float32 values in the same order of operations. Keep the two in step: every expression
 * here and in vec16.h, points16.h and contour.h has a twin there, written with the same
 * parentheses. The macros below are type-generic (float or float16 operands).
 *
 * Data layouts (all float32 unless said, structure of arrays, C order):
 *   camera float record, SP_CAM_STRIDE floats per camera:
 *     0 fx, 1 skew (K[0,1]), 2 cx, 3 fy, 4 cy, 5 k1, 6 k2, 7 p1, 8 p2, 9 k3,
 *     10..18 R row-major, 19..21 t, 22..24 camera centre (world), 25 width, 26 height,
 *     27 focal length for pixel -> metre conversion (fx + fy) / 2, 28..31 unused.
 *   camera int record, SP_CAMI_STRIDE ints per camera:
 *     0 width, 1 height, 2 offset of the camera's first pixel in per-pixel arrays,
 *     3 offset of its first word in the bit-packed silhouettes, 4 words per row.
 *   transforms: (people, particles, n_segments, 12): R row-major (9) then t (3); world = R p + t.
 *     The body layout (n_parts parts and n_segments segments per person) is the scene's: the
 *     host passes both as kernel arguments; per-(person, part) ranges are indexed
 *     person * n_parts + part.
 *   packed pixel (uint): bits 0..7 hue (q * 360/256 degrees), 8..15 saturation (q/255),
 *     16..23 value (q/255), bit 31 silhouette.
 *   bit-packed silhouette: bit (x & 31) of word  word_off + y * words_per_row + (x >> 5).
 *   body-map word (uint, per person and pixel): bits 0-2 the person's nearest own part (7 none; the layout is
 *   stratapose.backends.bodymap's, passed as -DSP_BODY_* build options),
 *     bits 3-31 its camera depth in whole millimetres.
 */
#pragma OPENCL FP_CONTRACT OFF

#define SP_CAM_STRIDE 32
#define SP_CAMI_STRIDE 8
#define SP_TRANSFORM_STRIDE 12
#define SP_MAX_CAMERAS 16
#define SP_MAX_STEPS 64

#define SP_HUE_SCALE 1.40625f /* 360 / 256, exact */

/* World point of segment-frame point p under transform T (12 floats). */
#define SP_POSE_X(T, px, py, pz) ((T)[0] * (px) + (T)[1] * (py) + (T)[2] * (pz) + (T)[9])
#define SP_POSE_Y(T, px, py, pz) ((T)[3] * (px) + (T)[4] * (py) + (T)[5] * (pz) + (T)[10])
#define SP_POSE_Z(T, px, py, pz) ((T)[6] * (px) + (T)[7] * (py) + (T)[8] * (pz) + (T)[11])
/* World direction of segment-frame direction n (rotation only). */
#define SP_ROT_X(T, nx, ny, nz) ((T)[0] * (nx) + (T)[1] * (ny) + (T)[2] * (nz))
#define SP_ROT_Y(T, nx, ny, nz) ((T)[3] * (nx) + (T)[4] * (ny) + (T)[5] * (nz))
#define SP_ROT_Z(T, nx, ny, nz) ((T)[6] * (nx) + (T)[7] * (ny) + (T)[8] * (nz))

/* World point to camera coordinates (x_cam = R X + t). */
#define SP_CAM_X(cam, X, Y, Z) ((cam)[10] * (X) + (cam)[11] * (Y) + (cam)[12] * (Z) + (cam)[19])
#define SP_CAM_Y(cam, X, Y, Z) ((cam)[13] * (X) + (cam)[14] * (Y) + (cam)[15] * (Z) + (cam)[20])
#define SP_CAM_Z(cam, X, Y, Z) ((cam)[16] * (X) + (cam)[17] * (Y) + (cam)[18] * (Z) + (cam)[21])

/* The n_segments transforms of particle p of person `person` (n_particles per person). */
#define SP_PARTICLE_TRANSFORMS(transforms, person, n_particles, p, n_segments) \
    ((transforms) + ((person) * (n_particles) + (p)) * ((n_segments) * SP_TRANSFORM_STRIDE))

/* The work item of a point kernel (one per person, layer part, particle; particle fastest):
 * declares p, l, person, part, start, end (the part's grid range) and Tp (the particle's
 * n_segments transforms), returning early for the padding items. Expects the kernels'
 * argument names. */
#define SP_POINT_ITEM()                                                                        \
    int i = get_global_id(0);                                                                  \
    if (i >= n_people * n_layer * n_particles) return;                                         \
    int p = i % n_particles;                                                                   \
    int pl = i / n_particles;                                                                  \
    int l = pl % n_layer;                                                                      \
    int person = pl / n_layer;                                                                 \
    int part = layer_parts[l];                                                                 \
    int start = part_start[person * n_parts + part];                                           \
    int end = part_start[person * n_parts + part + 1];                                         \
    __global const float* Tp = SP_PARTICLE_TRANSFORMS(transforms, person, n_particles, p, n_segments)

/* Silhouette bit of pixel (ix, iy) of camera record `cami` in the bit-packed silhouettes. */
inline uint sp_sil_bit(__global const uint* bits, __global const int* cami, int ix, int iy)
{
    uint word = bits[cami[3] + iy * cami[4] + (ix >> 5)];
    return (word >> (ix & 31)) & 1u;
}
