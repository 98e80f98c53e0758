/* stratapose public header for OpenCL cue plugins (OpenCL C 1.2), plugin API 1.
 *
 * Build a plugin's source with stratapose.plugin.opencl.build_program(ctx, source): it
 * inlines this header at the line  #include "stratapose_plugin.h"  (or before the source
 * when it has none) and builds with the engine's options. The functions are scalar, one
 * point per call, and do the engine's arithmetic in the engine's order (+ - * / only, no
 * contraction into fma, correctly rounded division), so a point projects to the very same
 * float32 pixel coordinates as in the engine's kernels and its NumPy reference
 * (stratapose.plugin.opencl.project is the NumPy twin). Every name here starts with sp_ or SP_,
 * and parameter and local names are lower case: define upper-case macros of your own only.
 *
 * Buffers (stratapose.plugin.opencl.DeviceFrame holds them on the device):
 *   cam_f   (C, SP_CAM_STRIDE) float, per camera:
 *             0 fx, 1 skew (0), 2 cx, 3 fy, 4 cy, 5 k1, 6 k2, 7 p1, 8 p2, 9 k3,
 *             10..18 R row-major, 19..21 t (world to camera: x = R X + t),
 *             22..24 camera centre (world), 25 width, 26 height, 27 (fx + fy) / 2, rest 0.
 *   cam_i   (C, SP_CAMI_STRIDE) int, per camera:
 *             0 width, 1 height, 2 offset of its first pixel in per-pixel arrays,
 *             3 offset of its first word in `bits`, 4 words per row (ceil(width / 32)), rest 0.
 *   bits    (n_words,) uint, the frame's bit-packed silhouettes: pixel (x, y) of camera c is
 *             bit (x & 31) of word cam_i[c][3] + y * cam_i[c][4] + (x >> 5); 1 = a person.
 *   transforms (people, particles, n_segments, SP_TRANSFORM_STRIDE) float, per segment
 *             R row-major (9) then t (3): segment point p is at R p + t in the world.
 *
 * Projection (the conventions'): camera coordinates x = R X + t; a point with z <= 0 is not
 * seen; normalised xn = x / z, yn = y / z; OpenCV distortion with k1 k2 p1 p2 k3; pixel
 * coordinates u = fx xd + cx, v = fy yd + cy; with pu = u + 0.5, pv = v + 0.5 the point is in
 * the image iff 0 <= pu < width and 0 <= pv < height, and its pixel is ((int)pu, (int)pv).
 */
#ifndef STRATAPOSE_PLUGIN_H
#define STRATAPOSE_PLUGIN_H

#pragma OPENCL FP_CONTRACT OFF

#define SP_PLUGIN_API 1
#define SP_CAM_STRIDE 32
#define SP_CAMI_STRIDE 8
#define SP_TRANSFORM_STRIDE 12

/* Camera c's float record in cam_f, and its int record in cam_i. */
inline __global const float* sp_camera(__global const float* cam_f, int c)
{
    return cam_f + c * SP_CAM_STRIDE;
}
inline __global const int* sp_camera_int(__global const int* cam_i, int c)
{
    return cam_i + c * SP_CAMI_STRIDE;
}

/* Fields of a camera float record (cam = sp_camera(cam_f, c)). */
#define SP_CAM_FX(cam) ((cam)[0])
#define SP_CAM_CX(cam) ((cam)[2])
#define SP_CAM_FY(cam) ((cam)[3])
#define SP_CAM_CY(cam) ((cam)[4])
#define SP_CAM_CENTRE_X(cam) ((cam)[22])
#define SP_CAM_CENTRE_Y(cam) ((cam)[23])
#define SP_CAM_CENTRE_Z(cam) ((cam)[24])
#define SP_CAM_WIDTH(cam) ((cam)[25])
#define SP_CAM_HEIGHT(cam) ((cam)[26])
#define SP_CAM_FOCAL(cam) ((cam)[27])
/* Fields of a camera int record (cami = sp_camera_int(cam_i, c)). */
#define SP_CAMI_WIDTH(cami) ((cami)[0])
#define SP_CAMI_HEIGHT(cami) ((cami)[1])
#define SP_CAMI_PIXEL_OFFSET(cami) ((cami)[2])
#define SP_CAMI_WORD_OFFSET(cami) ((cami)[3])
#define SP_CAMI_WORDS_PER_ROW(cami) ((cami)[4])

/* The n_segments transforms of particle p of person `person` (n_particles per person). */
inline __global const float* sp_particle_transforms(__global const float* transforms, int person,
                                                    int n_particles, int p, int n_segments)
{
    return transforms + (person * n_particles + p) * (n_segments * SP_TRANSFORM_STRIDE);
}

/* World point R p + t of segment-frame point (px, py, pz) under one transform tr (12 floats). */
inline void sp_pose_point(__global const float* tr, float px, float py, float pz, float* wx, float* wy, float* wz)
{
    *wx = tr[0] * px + tr[1] * py + tr[2] * pz + tr[9];
    *wy = tr[3] * px + tr[4] * py + tr[5] * pz + tr[10];
    *wz = tr[6] * px + tr[7] * py + tr[8] * pz + tr[11];
}

/* Camera coordinates R X + t of world point (wx, wy, wz). */
inline void sp_to_camera(__global const float* cam, float wx, float wy, float wz, float* xc, float* yc, float* z)
{
    *xc = cam[10] * wx + cam[11] * wy + cam[12] * wz + cam[19];
    *yc = cam[13] * wx + cam[14] * wy + cam[15] * wz + cam[20];
    *z = cam[16] * wx + cam[17] * wy + cam[18] * wz + cam[21];
}

/* Camera coordinates (z > 0) to distorted, shifted pixel coordinates pu = u + 0.5, pv = v + 0.5. */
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

/* 1 iff 0 <= pu < width and 0 <= pv < height (0 for NaN). */
inline int sp_in_image(__global const float* cam, float pu, float pv)
{
    return pu >= 0.0f && pu < cam[25] && pv >= 0.0f && pv < cam[26];
}

/* World point (wx, wy, wz) to (pu, pv) and camera depth z; returns 1 iff the point is in front (z > 0).
 * pu and pv are meaningless where it returns 0. */
inline int sp_project_raw(__global const float* cam, float wx, float wy, float wz, float* pu, float* pv, float* z)
{
    float xc, yc;
    sp_to_camera(cam, wx, wy, wz, &xc, &yc, z);
    sp_pixel(cam, xc, yc, *z, pu, pv);
    return *z > 0.0f;
}

/* World point to its pixel (ix, iy) and camera depth z; returns 1 iff the point is in front
 * and in the image (ix = (int)pu, iy = (int)pv), else 0 with ix = iy = 0. */
inline int sp_project(__global const float* cam, float wx, float wy, float wz, int* ix, int* iy, float* z)
{
    float pu, pv;
    int ok = sp_project_raw(cam, wx, wy, wz, &pu, &pv, z) && sp_in_image(cam, pu, pv);
    *ix = ok ? (int)pu : 0;
    *iy = ok ? (int)pv : 0;
    return ok;
}

/* Silhouette bit (0 or 1) of in-image pixel (ix, iy) of the camera whose int record is cami. */
inline uint sp_silhouette_bit(__global const uint* bits, __global const int* cami, int ix, int iy)
{
    uint word = bits[cami[3] + iy * cami[4] + (ix >> 5)];
    return (word >> (ix & 31)) & 1u;
}

#endif /* STRATAPOSE_PLUGIN_H */
