/* Occluding-contour extraction from contour rings, shared by the edge kernels.
 *
 * A contour ring is a closed loop of K surface samples (point, outward normal) in one
 * segment's frame, ordered around the segment axis, built once per scene on the host
 * (engine/backends/rings.py). For a camera with centre e (taken into the segment frame),
 * s_k = n_k . (p_k - e) changes sign where the ring crosses the occluding contour; each sign
 * change between samples k-1 and k gives one contour point by linear interpolation at
 * lam = s_{k-1} / (s_{k-1} - s_k), posed to the world, its normal made perpendicular to the
 * view ray and normalised. The whole loop is written out in edge.cl (no function pointers in
 * OpenCL C); this header holds the pieces.
 */

/* Camera centre (cx, cy, cz) in the frame of segment transform T: R^T (c - t). */
#define SP_INV_X(T, ox, oy, oz) ((T)[0] * (ox) + (T)[3] * (oy) + (T)[6] * (oz))
#define SP_INV_Y(T, ox, oy, oz) ((T)[1] * (ox) + (T)[4] * (oy) + (T)[7] * (oz))
#define SP_INV_Z(T, ox, oy, oz) ((T)[2] * (ox) + (T)[5] * (oy) + (T)[8] * (oz))

/* Membership of V (inside every silhouette) of the point whose shifted pixel in camera j is
 * (u0[j] + f du[j], v0[j] + f dv[j]); cameras with use[j] == 0, and cameras whose image the
 * point is outside, do not constrain it. Camera *first is tested first; on return it holds the
 * camera that put the point outside V (unchanged when inside), so that a walk outside V
 * usually needs one lookup a step. The order changes nothing but the time taken. */
inline int sp_in_v(const float* u0, const float* v0, const float* du, const float* dv,
                   const int* use, float f, __global const float* cams,
                   __global const int* cami, __global const uint* sil_bits, int n_cameras,
                   int* first)
{
    int j0 = *first;
    for (int jj = 0; jj < n_cameras; ++jj) {
        int j = jj == 0 ? j0 : (jj <= j0 ? jj - 1 : jj);
        if (!use[j]) continue;
        float pu = u0[j] + f * du[j];
        float pv = v0[j] + f * dv[j];
        __global const float* cam = cams + j * SP_CAM_STRIDE;
        if (!sp_in_image(cam, pu, pv)) continue;
        if (!sp_sil_bit(sil_bits, cami + j * SP_CAMI_STRIDE, (int)pu, (int)pv)) {
            *first = j;
            return 0;
        }
    }
    return 1;
}

/* The paper's multi-view line search from contour point X along unit normal N, as a
 * linearised multi-view Bresenham walk: in every camera the pixel track of X + t N,
 * |t| <= t_max, is taken as the straight line through the projections at t = 0 and t = +t_max
 * (the -t side mirrored), ns steps per direction, ns = floor(S) + 1 with S the largest pixel
 * displacement (L-infinity, any camera) over t_max, capped at SP_MAX_STEPS, so the
 * fastest-moving projection advances at most one pixel a step. Steps alternate +t, -t; at
 * the first step k whose membership of V differs from X's the crossing is taken halfway back:
 * returns (k - 0.5) / ns = min(|t|, t_max) / t_max; 1 when there is no crossing. A camera
 * where X, X + t_max N or X - t_max N is behind it takes no part. */
inline float sp_edge_search(float X, float Y, float Z, float NX, float NY, float NZ,
                            float t_max, __global const float* cams, __global const int* cami,
                            __global const uint* sil_bits, int n_cameras)
{
    float u0[SP_MAX_CAMERAS], v0[SP_MAX_CAMERAS], du[SP_MAX_CAMERAS], dv[SP_MAX_CAMERAS];
    int use[SP_MAX_CAMERAS];
    float S = 0.0f;
    for (int j = 0; j < n_cameras; ++j) {
        __global const float* cam = cams + j * SP_CAM_STRIDE;
        float xc = SP_CAM_X(cam, X, Y, Z);
        float yc = SP_CAM_Y(cam, X, Y, Z);
        float z = SP_CAM_Z(cam, X, Y, Z);
        float ax = t_max * (cam[10] * NX + cam[11] * NY + cam[12] * NZ);
        float ay = t_max * (cam[13] * NX + cam[14] * NY + cam[15] * NZ);
        float az = t_max * (cam[16] * NX + cam[17] * NY + cam[18] * NZ);
        use[j] = z > 0.0f && z + az > 0.0f && z - az > 0.0f;
        if (!use[j]) continue;
        float pu0, pv0, pup, pvp;
        sp_pixel(cam, xc, yc, z, &pu0, &pv0);
        sp_pixel(cam, xc + ax, yc + ay, z + az, &pup, &pvp);
        u0[j] = pu0;
        v0[j] = pv0;
        du[j] = pup - pu0;
        dv[j] = pvp - pv0;
        float a;
        a = du[j] < 0.0f ? -du[j] : du[j];
        S = a > S ? a : S;
        a = dv[j] < 0.0f ? -dv[j] : dv[j];
        S = a > S ? a : S;
    }
    int ns = S < (float)SP_MAX_STEPS ? (int)S + 1 : SP_MAX_STEPS;
    ns = ns > SP_MAX_STEPS ? SP_MAX_STEPS : ns;
    float fns = (float)ns;
    int first = 0;
    int m0 = sp_in_v(u0, v0, du, dv, use, 0.0f, cams, cami, sil_bits, n_cameras, &first);
    for (int k = 1; k <= ns; ++k) {
        float f = (float)k / fns;
        if (sp_in_v(u0, v0, du, dv, use, f, cams, cami, sil_bits, n_cameras, &first) != m0
            || sp_in_v(u0, v0, du, dv, use, -f, cams, cami, sil_bits, n_cameras, &first) != m0)
            return ((float)k - 0.5f) / fns;
    }
    return 1.0f;
}
