/* Occluding-contour points of contour rings, 16 rings at a time, and the multi-view line
 * search, one contour point at a time (shared by the edge kernels).
 *
 * A contour ring (engine/backends/packing/rings.py) is an elliptic cross-section of a body-model
 * primitive, in its segment's frame: p(th) = P0 + cos Pc + sin Ps, outward normal
 * n(th) = N0 + cos Nc + sin Ns, 21 coefficients (rows 0-2 P0, 3-5 Pc, 6-8 Ps, 9-11 N0,
 * 12-14 Nc, 15-17 Ns, 18 G0, 19 A0, 20 B0). Rings come in blocks of 16 rings of one segment
 * (lane l = ring l of the block; padding rings have valid = 0); row r of block b's rings is
 * the float16 at r * NT + b * 16. Seen from a camera centre e (in the segment frame),
 * n . (p - e) = g + a cos + b sin with g = G0 - N0 . e, a = A0 - Nc . e, b = B0 - Ns . e; its
 * two zeros, where d = a^2 + b^2 - g^2 > 0, are the ring's contour points
 *   slot 0: (cos, sin) = ((-g) a - b q, (-g) b + a q) / r2,
 *   slot 1: (cos, sin) = ((-g) a + b q, (-g) b - a q) / r2,    q = sqrt(d), r2 = a^2 + b^2.
 */

/* Camera centre (cx, cy, cz) in the frame of segment transform T: R^T (c - t). */
#define SP_INV_X(T, ox, oy, oz) ((T)[0] * (ox) + (T)[3] * (oy) + (T)[6] * (oz))
#define SP_INV_Y(T, ox, oy, oz) ((T)[1] * (ox) + (T)[4] * (oy) + (T)[7] * (oz))
#define SP_INV_Z(T, ox, oy, oz) ((T)[2] * (ox) + (T)[5] * (oy) + (T)[8] * (oz))

/* Row r of the 16 rings at `base` (a block's first ring) of the coefficient rows (stride NT). */
#define SP_RING(rings, NT, base, r) SP_LOAD16((rings) + (r) * (NT) + (base))

/* Solve the 16 rings at `base` for a camera centre (ex, ey, ez) in their segment frame:
 * cos/sin of both zeros (slot 0: *c0, *s0; slot 1: *c1, *s1); returns the mask of rings
 * with two contour points (valid, d > 0). */
inline int16 sp_ring_solve16(__global const float* rings, int NT, int base, __global const float* ring_valid,
                             float ex, float ey, float ez, float16* c0, float16* s0, float16* c1, float16* s1)
{
    float16 g = SP_RING(rings, NT, base, 18) - (SP_RING(rings, NT, base, 9) * ex + SP_RING(rings, NT, base, 10) * ey
                                                + SP_RING(rings, NT, base, 11) * ez);
    float16 a = SP_RING(rings, NT, base, 19) - (SP_RING(rings, NT, base, 12) * ex + SP_RING(rings, NT, base, 13) * ey
                                                + SP_RING(rings, NT, base, 14) * ez);
    float16 b = SP_RING(rings, NT, base, 20) - (SP_RING(rings, NT, base, 15) * ex + SP_RING(rings, NT, base, 16) * ey
                                                + SP_RING(rings, NT, base, 17) * ez);
    float16 r2 = a * a + b * b;
    float16 d = r2 - g * g;
    int16 ok = (SP_LOAD16(ring_valid + base) > 0.5f) & (d > 0.0f);
    float16 q = sqrt(ok ? d : 0.0f);
    float16 ir = 1.0f / (ok ? r2 : 1.0f);
    float16 ga = (-g) * a, gb = (-g) * b;
    *c0 = (ga - b * q) * ir;
    *s0 = (gb + a * q) * ir;
    *c1 = (ga + b * q) * ir;
    *s1 = (gb - a * q) * ir;
    return ok;
}

/* Ring point (or normal, with first row r = 9) at (cs, sn): row r + axis of P0 + cs Pc + sn Ps. */
#define SP_RING_AT(rings, NT, base, r, cs, sn)                                                     \
    (SP_RING(rings, NT, base, (r)) + (cs) * SP_RING(rings, NT, base, (r) + 3) + (sn) * SP_RING(rings, NT, base, (r) + 6))

/* Membership of V (inside every silhouette) of the lanes' points whose shifted pixel in camera
 * j is (u0[j] + f du[j], v0[j] + f dv[j]); lanes with use[j] == 0, and lanes outside camera j's
 * image, are not constrained by camera j. Returns an int16 mask (valid in the `active` lanes).
 * (Caching each camera's gathered silhouette words between steps was measured slower: with the
 * lanes walking independently some lane's word changes at nearly every step.) */
inline int16 sp_in_v16(const float16* u0, const float16* v0, const float16* du, const float16* dv,
                       const int16* use, int16 active, float16 f, __global const float* cams,
                       __global const int* cami, __global const uint* sil_bits, int n_cameras)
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
        inside &= ~inimg | (sp_sil_bit16(sil_bits, ci, ix, iy) != 0);
        if (!SP_ANY16(inside & active)) break; /* every active lane outside V already */
    }
    return inside;
}

/* The paper's multi-view line search, as a linearised multi-view Bresenham walk: in every
 * camera the pixel track of X + t N (N the contour point's unit normal), |t| <= t_max, is the
 * straight line through the projections at t = 0 and t = +t_max (the -t side mirrored), ns
 * steps per direction, ns = floor(S) + 1 with S the largest pixel displacement (L-infinity, any
 * camera) over t_max, capped at SP_MAX_STEPS, so the fastest-moving projection advances at
 * most one pixel a step. Steps alternate +t, -t; at the first step k whose membership of V
 * differs from X's the crossing is taken halfway back: (k - 0.5) / ns = min(|t|, t_max) / t_max;
 * 1 when there is no crossing. A camera where X, X + t_max N or X - t_max N is behind it takes
 * no part.
 *
 * The 16 lanes walk 16 contour points at once, each at its own step k: a lane whose walk ends
 * (a crossing, or k = ns) is free, and free lanes take the next set-up batch's points
 * (sp_walks_feed) while the others go on, so a point that crosses at the first step does not wait for one that walks
 * all ns steps (a third of the points, near the true pose, find no crossing).
 */
#define SP_SLOTS 2 /* walk set-ups buffered per item (a power of two) */

/* Walk set-ups of 16 contour points, one per lane (lanes with live = 0 hold none). */
typedef struct {
    float16 u0[SP_MAX_CAMERAS], v0[SP_MAX_CAMERAS], du[SP_MAX_CAMERAS], dv[SP_MAX_CAMERAS];
    int16 use[SP_MAX_CAMERAS];
    int16 ns, m0, live;
    float16 fns;
} sp_walk_batch;

/* 16 walks, each lane at its own step k of its own point. */
typedef struct {
    float16 u0[SP_MAX_CAMERAS], v0[SP_MAX_CAMERAS], du[SP_MAX_CAMERAS], dv[SP_MAX_CAMERAS];
    int16 use[SP_MAX_CAMERAS];
    int16 k, ns, m0, active;
    float16 fns;
} sp_walker;

inline void sp_walker_init(sp_walker* w, int n_cameras)
{
    for (int j = 0; j < n_cameras; ++j) {
        w->u0[j] = w->v0[j] = w->du[j] = w->dv[j] = 0.0f;
        w->use[j] = 0;
    }
    w->k = 0;
    w->ns = 1;
    w->m0 = 0;
    w->active = 0;
    w->fns = 1.0f;
}

/* Set up the walks from the points X, Y, Z with unit normals NX, NY, NZ in lanes `live`:
 * per camera the pixel track, the step count and X's membership of V. */
inline void sp_walk_setup16(sp_walk_batch* b, float16 X, float16 Y, float16 Z, float16 NX, float16 NY,
                            float16 NZ, int16 live, float t_max, __global const float* cams,
                            __global const int* cami, __global const uint* sil_bits, int n_cameras)
{
    float16 S = 0.0f;
    for (int j = 0; j < n_cameras; ++j) {
        __global const float* cam = cams + j * SP_CAM_STRIDE;
        float16 xc = SP_CAM_X(cam, X, Y, Z);
        float16 yc = SP_CAM_Y(cam, X, Y, Z);
        float16 z = SP_CAM_Z(cam, X, Y, Z);
        float16 ax = t_max * (cam[10] * NX + cam[11] * NY + cam[12] * NZ);
        float16 ay = t_max * (cam[13] * NX + cam[14] * NY + cam[15] * NZ);
        float16 az = t_max * (cam[16] * NX + cam[17] * NY + cam[18] * NZ);
        int16 u = live & (z > 0.0f) & (z + az > 0.0f) & (z - az > 0.0f);
        float16 pu0, pv0, pup, pvp;
        sp_pixel16(cam, xc, yc, z, &pu0, &pv0);
        sp_pixel16(cam, xc + ax, yc + ay, z + az, &pup, &pvp);
        b->use[j] = u;
        b->u0[j] = u ? pu0 : 0.0f;
        b->v0[j] = u ? pv0 : 0.0f;
        b->du[j] = u ? pup - pu0 : 0.0f;
        b->dv[j] = u ? pvp - pv0 : 0.0f;
        float16 a = b->du[j] < 0.0f ? -b->du[j] : b->du[j];
        S = (u & (a > S)) ? a : S;
        a = b->dv[j] < 0.0f ? -b->dv[j] : b->dv[j];
        S = (u & (a > S)) ? a : S;
    }
    int16 ns = S < (float)SP_MAX_STEPS ? convert_int16(S < (float)SP_MAX_STEPS ? S : 0.0f) + 1 : SP_MAX_STEPS;
    ns = ns > SP_MAX_STEPS ? SP_MAX_STEPS : ns;
    b->ns = ns;
    b->fns = convert_float16(ns);
    b->m0 = sp_in_v16(b->u0, b->v0, b->du, b->dv, b->use, live, 0.0f * b->fns, cams, cami, sil_bits, n_cameras);
    b->live = live;
}

/* Lanes `take` of the walker start the walks of batch b (those that are live). */
inline void sp_walk_take16(sp_walker* w, const sp_walk_batch* b, int16 take, int n_cameras)
{
    for (int j = 0; j < n_cameras; ++j) {
        w->u0[j] = take ? b->u0[j] : w->u0[j];
        w->v0[j] = take ? b->v0[j] : w->v0[j];
        w->du[j] = take ? b->du[j] : w->du[j];
        w->dv[j] = take ? b->dv[j] : w->dv[j];
        w->use[j] = take ? b->use[j] : w->use[j];
    }
    w->ns = take ? b->ns : w->ns;
    w->fns = take ? b->fns : w->fns;
    w->m0 = take ? b->m0 : w->m0;
    w->k = take ? 0 : w->k;
    w->active |= take & b->live;
}

/* One step of every active walk. Returns the sum of the values of the walks that end at this
 * step; *n_end gets their number. */
inline float sp_walk_step16(sp_walker* w, __global const float* cams, __global const int* cami,
                            __global const uint* sil_bits, int n_cameras, int* n_end)
{
    int16 act = w->active;
    w->k = act ? w->k + 1 : w->k;
    float16 fk = convert_float16(w->k);
    float16 f = fk / w->fns;
    int16 plus = sp_in_v16(w->u0, w->v0, w->du, w->dv, w->use, act, f, cams, cami, sil_bits, n_cameras);
    int16 minus = sp_in_v16(w->u0, w->v0, w->du, w->dv, w->use, act, -f, cams, cami, sil_bits, n_cameras);
    int16 hit = act & ((plus != w->m0) | (minus != w->m0));
    int16 end = hit | (act & (w->k >= w->ns));
    float16 r = hit ? (fk - 0.5f) / w->fns : 1.0f;
    w->active = act & ~end;
    *n_end = -SP_HSUM16(end);
    return SP_HSUM16(end ? r : 0.0f);
}

/* Smallest lane of an int16. */
inline int sp_min16(int16 v)
{
    int8 a = v.lo < v.hi ? v.lo : v.hi;
    int4 b = a.lo < a.hi ? a.lo : a.hi;
    int2 c = b.lo < b.hi ? b.lo : b.hi;
    return c.x < c.y ? c.x : c.y;
}

/* The item's walks: contour points are queued by 16 (sp_walks_push), set up 16 at a time
 * into SP_SLOTS buffered batches, and every walker lane whose walk has ended takes the point of
 * its lane in the next batch, so the lanes run independently while the set-ups stay 16 wide. */
typedef struct {
    sp_walker w;
    sp_walk_batch slot[SP_SLOTS];
    int16 next; /* per lane: the batch it takes next */
    int made;   /* batches set up so far */
    float total;
    int count;
} sp_walks;

inline void sp_walks_init(sp_walks* s, int n_cameras)
{
    sp_walker_init(&s->w, n_cameras);
    s->next = 0;
    s->made = 0;
    s->total = 0.0f;
    s->count = 0;
}

/* Idle lanes take their next batch while one is ready (a lane whose point in it is not live
 * goes straight on to the following one). */
inline void sp_walks_feed(sp_walks* s, int n_cameras)
{
    for (;;) {
        int16 can = ~s->w.active & (s->next < s->made);
        if (!SP_ANY16(can)) return;
        for (int q = 0; q < SP_SLOTS; ++q) {
            int16 m = can & ((s->next & (SP_SLOTS - 1)) == q);
            if (SP_ANY16(m)) sp_walk_take16(&s->w, &s->slot[q], m, n_cameras);
        }
        s->next = can ? s->next + 1 : s->next;
    }
}

inline void sp_walks_step(sp_walks* s, __global const float* cams, __global const int* cami,
                          __global const uint* sil_bits, int n_cameras)
{
    int ne;
    s->total += sp_walk_step16(&s->w, cams, cami, sil_bits, n_cameras, &ne);
    s->count += ne;
    sp_walks_feed(s, n_cameras);
}

/* Add a batch of 16 points (lanes `live`): first walk until every lane has taken the batch
 * whose slot it reuses. */
inline void sp_walks_push(sp_walks* s, float16 X, float16 Y, float16 Z, float16 NX, float16 NY, float16 NZ,
                          int16 live, float t_max, __global const float* cams, __global const int* cami,
                          __global const uint* sil_bits, int n_cameras)
{
    while (sp_min16(s->next) < s->made - (SP_SLOTS - 1)) sp_walks_step(s, cams, cami, sil_bits, n_cameras);
    sp_walk_setup16(&s->slot[s->made & (SP_SLOTS - 1)], X, Y, Z, NX, NY, NZ, live, t_max, cams, cami, sil_bits,
                    n_cameras);
    s->made += 1;
    sp_walks_feed(s, n_cameras);
}

/* Walk everything pushed to its end. */
inline void sp_walks_finish(sp_walks* s, __global const float* cams, __global const int* cami,
                            __global const uint* sil_bits, int n_cameras)
{
    sp_walks_feed(s, n_cameras);
    while (SP_ANY16(s->w.active)) sp_walks_step(s, cams, cami, sil_bits, n_cameras);
}
