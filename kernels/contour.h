/* Occluding-contour extraction from contour rings and the multi-view line search, 16 rings
 * at a time (shared by the edge kernels).
 *
 * A contour ring is a closed loop of K surface samples (point, outward normal) in one
 * segment's frame, ordered around the segment axis, built once per scene on the host
 * (engine/backends/rings.py). Rings come in blocks of 16 rings of one segment (lane l of a
 * float16 = ring l of the block; padding rings have valid = 0); sample k of a block's rings is
 * the float16 at ((block * K + k) * 16) of each sample row. For a camera with centre e (taken
 * into the segment frame), s_k = n_k . (p_k - e) changes sign where a ring crosses the
 * occluding contour. Pairs (k, k + 1 mod K) are scanned for k = 0..K-1; the first two sign
 * changes of each ring give its (at most two) contour points, by linear interpolation at
 * lam = s_k / (s_k - s_{k+1}), posed to the world, the normal made perpendicular to the view
 * ray and normalised (edge search only).
 */

/* Camera centre (cx, cy, cz) in the frame of segment transform T: R^T (c - t). */
#define SP_INV_X(T, ox, oy, oz) ((T)[0] * (ox) + (T)[3] * (oy) + (T)[6] * (oz))
#define SP_INV_Y(T, ox, oy, oz) ((T)[1] * (ox) + (T)[4] * (oy) + (T)[7] * (oz))
#define SP_INV_Z(T, ox, oy, oz) ((T)[2] * (ox) + (T)[5] * (oy) + (T)[8] * (oz))

/* Membership of V (inside every silhouette) of the lanes' points whose shifted pixel in camera
 * j is (u0[j] + f du[j], v0[j] + f dv[j]); lanes with use[j] == 0, and lanes outside camera j's
 * image, are not constrained by camera j. Returns an int16 mask (valid in the `active` lanes).
 * wi[j], wv[j]: the silhouette words last gathered in camera j (index, value) by this walk
 * direction; when no active lane's word index changed (a step moves at most one pixel, and a
 * word holds 32 pixels of a row), they are reused instead of gathered again. */
inline int16 sp_in_v16(const float16* u0, const float16* v0, const float16* du, const float16* dv,
                       const int16* use, int16 active, int16* wi, uint16* wv, float16 f,
                       __global const float* cams, __global const int* cami,
                       __global const uint* sil_bits, int n_cameras)
{
    int16 inside = -1;
    for (int j = 0; j < n_cameras; ++j) {
        float16 pu = u0[j] + f * du[j];
        float16 pv = v0[j] + f * dv[j];
        __global const float* cam = cams + j * SP_CAM_STRIDE;
        __global const int* ci = cami + j * SP_CAMI_STRIDE;
        int16 inimg = use[j] & sp_in_image16(cam, pu, pv);
        int16 ix = convert_int16(inimg ? pu : 0.0f);
        int16 iy = convert_int16(inimg ? pv : 0.0f);
        int16 widx = ci[3] + iy * ci[4] + (ix >> 5);
        if (SP_ANY16(active & inimg & (widx != wi[j]))) {
            wv[j] = SP_GATHER_U16(sil_bits, widx);
            wi[j] = widx;
        }
        int16 bit = as_int16((wv[j] >> as_uint16(ix & 31)) & 1u);
        inside &= ~inimg | (bit != 0);
        if (!SP_ANY16(inside & active)) break; /* every active lane outside V already */
    }
    return inside;
}

/* The paper's multi-view line search from contour points X along unit normals N (lanes where
 * `ok`), as a linearised multi-view Bresenham walk: in every camera the pixel track of
 * X + t N, |t| <= t_max, is the straight line through the projections at t = 0 and t = +t_max
 * (the -t side mirrored), ns steps per direction, ns = floor(S) + 1 with S the largest pixel
 * displacement (L-infinity, any camera) over t_max, capped at SP_MAX_STEPS, so the
 * fastest-moving projection advances at most one pixel a step. Steps alternate +t, -t; at
 * the first step k whose membership of V differs from X's the crossing is taken halfway back:
 * (k - 0.5) / ns = min(|t|, t_max) / t_max; 1 when there is no crossing. A camera where X,
 * X + t_max N or X - t_max N is behind it takes no part.
 */
inline float16 sp_edge_search16(float16 X, float16 Y, float16 Z, float16 NX, float16 NY, float16 NZ,
                                int16 ok, float t_max, __global const float* cams,
                                __global const int* cami, __global const uint* sil_bits,
                                int n_cameras)
{
    float16 u0[SP_MAX_CAMERAS], v0[SP_MAX_CAMERAS], du[SP_MAX_CAMERAS], dv[SP_MAX_CAMERAS];
    int16 use[SP_MAX_CAMERAS];
    float16 S = 0.0f;
    for (int j = 0; j < n_cameras; ++j) {
        __global const float* cam = cams + j * SP_CAM_STRIDE;
        float16 xc = SP_CAM_X(cam, X, Y, Z);
        float16 yc = SP_CAM_Y(cam, X, Y, Z);
        float16 z = SP_CAM_Z(cam, X, Y, Z);
        float16 ax = t_max * (cam[10] * NX + cam[11] * NY + cam[12] * NZ);
        float16 ay = t_max * (cam[13] * NX + cam[14] * NY + cam[15] * NZ);
        float16 az = t_max * (cam[16] * NX + cam[17] * NY + cam[18] * NZ);
        int16 u = ok & (z > 0.0f) & (z + az > 0.0f) & (z - az > 0.0f);
        float16 pu0, pv0, pup, pvp;
        sp_pixel16(cam, xc, yc, z, &pu0, &pv0);
        sp_pixel16(cam, xc + ax, yc + ay, z + az, &pup, &pvp);
        use[j] = u;
        u0[j] = u ? pu0 : 0.0f;
        v0[j] = u ? pv0 : 0.0f;
        du[j] = u ? pup - pu0 : 0.0f;
        dv[j] = u ? pvp - pv0 : 0.0f;
        float16 a = du[j] < 0.0f ? -du[j] : du[j];
        S = (u & (a > S)) ? a : S;
        a = dv[j] < 0.0f ? -dv[j] : dv[j];
        S = (u & (a > S)) ? a : S;
    }
    int16 ns = S < (float)SP_MAX_STEPS ? convert_int16(S < (float)SP_MAX_STEPS ? S : 0.0f) + 1 : SP_MAX_STEPS;
    ns = ns > SP_MAX_STEPS ? SP_MAX_STEPS : ns;
    float16 fns = convert_float16(ns);
    int16 wi_p[SP_MAX_CAMERAS], wi_m[SP_MAX_CAMERAS];
    uint16 wv_p[SP_MAX_CAMERAS], wv_m[SP_MAX_CAMERAS];
    for (int j = 0; j < n_cameras; ++j) {
        wi_p[j] = -1;
        wv_p[j] = 0;
    }
    int16 m0 = sp_in_v16(u0, v0, du, dv, use, ok, wi_p, wv_p, 0.0f * fns, cams, cami, sil_bits, n_cameras);
    for (int j = 0; j < n_cameras; ++j) { /* both directions start from the words at t = 0 */
        wi_m[j] = wi_p[j];
        wv_m[j] = wv_p[j];
    }
    float16 result = 1.0f;
    int16 done = ~ok;
    for (int k = 1; k <= SP_MAX_STEPS; ++k) {
        int16 active = ~done & (k <= ns);
        if (!SP_ANY16(active)) break;
        float16 f = (float)k / fns;
        int16 plus = sp_in_v16(u0, v0, du, dv, use, active, wi_p, wv_p, f, cams, cami, sil_bits, n_cameras);
        int16 minus = sp_in_v16(u0, v0, du, dv, use, active, wi_m, wv_m, -f, cams, cami, sil_bits, n_cameras);
        int16 hit = active & ((plus != m0) | (minus != m0));
        result = hit ? ((float)k - 0.5f) / fns : result;
        done |= hit;
    }
    return result;
}
