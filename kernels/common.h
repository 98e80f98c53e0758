/* stratapose shared kernel header (OpenCL C 1.2).
 *
 * Included (textually, by the host) at the top of every .cl file. Numerics follow the
 * conventions: no contraction of a*b+c into fma, no fast-math; arithmetic is + - * / and
 * sqrt only, so the NumPy reference (engine/backends/reference*.py) computes the very same
 * float32 values in the same order of operations. Keep the two in step: every expression
 * here has a twin there, written with the same parentheses.
 *
 * Data layouts (all float32 unless said, structure of arrays, C order):
 *   camera float record, SP_CAM_STRIDE floats per camera:
 *     0 fx, 1 skew (K[0,1]), 2 cx, 3 fy, 4 cy, 5 k1, 6 k2, 7 p1, 8 p2, 9 k3,
 *     10..18 R row-major, 19..21 t, 22..24 camera centre (world), 25 width, 26 height,
 *     27 focal length for pixel -> metre conversion (fx + fy) / 2, 28..31 unused.
 *   camera int record, SP_CAMI_STRIDE ints per camera:
 *     0 width, 1 height, 2 offset of the camera's first pixel in per-pixel arrays,
 *     3 offset of its first word in the bit-packed silhouettes, 4 words per row.
 *   transforms: (people, particles, 13, 12): R row-major (9) then t (3); world = R p + t.
 *   packed pixel (uint): bits 0..7 hue (q * 360/256 degrees), 8..15 saturation (q/255),
 *     16..23 value (q/255), bit 31 silhouette.
 *   bit-packed silhouette: bit (x & 31) of word  word_off + y * words_per_row + (x >> 5).
 */
#pragma OPENCL FP_CONTRACT OFF

#define SP_CAM_STRIDE 32
#define SP_CAMI_STRIDE 8
#define SP_TRANSFORM_STRIDE 12
#define SP_SEGMENTS 13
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

/* Camera coordinates (z > 0) to shifted pixel coordinates pu = u + 0.5, pv = v + 0.5 with the
 * OpenCV model (distortion k1 k2 p1 p2 k3). */
inline void sp_pixel(__global const float* cam, float xc, float yc, float z, float* pu, float* pv)
{
    float iz = 1.0f / z;
    float xn = xc * iz;
    float yn = yc * iz;
    float r2 = xn * xn + yn * yn;
    float radial = 1.0f + r2 * (cam[5] + r2 * (cam[6] + r2 * cam[9]));
    float a1 = 2.0f * xn * yn;
    float xd = xn * radial + cam[7] * a1 + cam[8] * (r2 + 2.0f * xn * xn);
    float yd = yn * radial + cam[7] * (r2 + 2.0f * yn * yn) + cam[8] * a1;
    *pu = cam[0] * xd + cam[1] * yd + cam[2] + 0.5f;
    *pv = cam[3] * yd + cam[4] + 0.5f;
}

/* Project a world point into camera `cam`. Returns 1 when the point is in front of the camera
 * (z > 0), writing the shifted pixel coordinates and the camera depth z; 0 otherwise. No
 * image test. */
inline int sp_project_raw(__global const float* cam, float X, float Y, float Z,
                          float* pu, float* pv, float* zc)
{
    float z = SP_CAM_Z(cam, X, Y, Z);
    if (!(z > 0.0f)) return 0;
    sp_pixel(cam, SP_CAM_X(cam, X, Y, Z), SP_CAM_Y(cam, X, Y, Z), z, pu, pv);
    *zc = z;
    return 1;
}

/* In-image test of shifted pixel coordinates: 0 <= pu < w and 0 <= pv < h (false for NaN). */
inline int sp_in_image(__global const float* cam, float pu, float pv)
{
    return pu >= 0.0f && pu < cam[25] && pv >= 0.0f && pv < cam[26];
}

/* Project and test: 1 when in front and in the image, with the pixel (ix, iy) and depth. */
inline int sp_project(__global const float* cam, float X, float Y, float Z,
                      int* ix, int* iy, float* zc)
{
    float pu, pv;
    if (!sp_project_raw(cam, X, Y, Z, &pu, &pv, zc)) return 0;
    if (!sp_in_image(cam, pu, pv)) return 0;
    *ix = (int)pu; /* truncation after the >= 0 test */
    *iy = (int)pv;
    return 1;
}

/* Silhouette bit of pixel (ix, iy) of camera record `cami` in the bit-packed silhouettes. */
inline uint sp_sil_bit(__global const uint* bits, __global const int* cami, int ix, int iy)
{
    uint word = bits[cami[3] + iy * cami[4] + (ix >> 5)];
    return (word >> (ix & 31)) & 1u;
}

/* Colour match of an image pixel (h, s, v) with a model colour (mh, ms, mv): 1 when any of the
 * three conditions holds. Hue in degrees, s and v in [0, 1]. printed = 0 is stratapose's
 * corrected reading of the paper; printed = 1 the conditions as printed (saturation tests of
 * conditions 2 and 3 swapped). */
inline int sp_colour_match(float h, float s, float v, float mh, float ms, float mv,
                           float k_black, float k_colour, float k_hue, float k_sat, int printed)
{
    if (v < k_black && mv < k_black) return 1;
    if (!(v > k_black && mv > k_black)) return 0;
    float dh = h - mh;
    dh = dh < 0.0f ? -dh : dh;
    dh = dh > 180.0f ? 360.0f - dh : dh;
    float ds = s - ms;
    ds = ds < 0.0f ? -ds : ds;
    int grey = s < k_colour && ms < k_colour;
    int sat = s > k_colour && ms > k_colour;
    int close = dh < k_hue && ds < k_sat;
    if (printed) return sat || (grey && close);
    return grey || (sat && close);
}
