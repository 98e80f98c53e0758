/* 16-lane helpers: kernels process 16 points (or 16 rings) per step in float16 vectors.
 *
 * PoCL does not vectorise a work-item loop around a kernel-level loop, so the kernels
 * vectorise explicitly: lane l of a float16 holds point (or ring) l of a block of 16. The
 * arithmetic is elementwise, in the order of the NumPy reference (engine/backends/reference/ops.py), so the
 * results are the same float32 values. Comparisons give int16 masks (-1 true, 0 false).
 * Measured here: 4-5x faster than the scalar loop for overlap and colour.
 */
#define SP_LANES 16

#define SP_LANES_OF(v) v.s0, v.s1, v.s2, v.s3, v.s4, v.s5, v.s6, v.s7, v.s8, v.s9, v.sa, v.sb, v.sc, v.sd, v.se, v.sf
/* Gather buf[idx] for the 16 lanes of int16 idx. */
#define SP_GATHER_U16(buf, idx) ((uint16)((buf)[(idx).s0], (buf)[(idx).s1], (buf)[(idx).s2], (buf)[(idx).s3], \
    (buf)[(idx).s4], (buf)[(idx).s5], (buf)[(idx).s6], (buf)[(idx).s7], (buf)[(idx).s8], (buf)[(idx).s9], \
    (buf)[(idx).sa], (buf)[(idx).sb], (buf)[(idx).sc], (buf)[(idx).sd], (buf)[(idx).se], (buf)[(idx).sf]))
#define SP_GATHER_F16(buf, idx) ((float16)((buf)[(idx).s0], (buf)[(idx).s1], (buf)[(idx).s2], (buf)[(idx).s3], \
    (buf)[(idx).s4], (buf)[(idx).s5], (buf)[(idx).s6], (buf)[(idx).s7], (buf)[(idx).s8], (buf)[(idx).s9], \
    (buf)[(idx).sa], (buf)[(idx).sb], (buf)[(idx).sc], (buf)[(idx).sd], (buf)[(idx).se], (buf)[(idx).sf]))
/* The 16 consecutive floats at p, as 16 scalar loads that the compiler merges into one vector
 * load. PoCL's vload16 is an out-of-line call here, and every call spilled all live vector
 * registers to the stack (measured: the edge kernels spent most of their time so). */
#define SP_LOAD16(p) ((float16)((p)[0], (p)[1], (p)[2], (p)[3], (p)[4], (p)[5], (p)[6], (p)[7], \
    (p)[8], (p)[9], (p)[10], (p)[11], (p)[12], (p)[13], (p)[14], (p)[15]))
/* Sum of the 16 lanes (in lane order). */
#define SP_HSUM16(v) ((v).s0 + (v).s1 + (v).s2 + (v).s3 + (v).s4 + (v).s5 + (v).s6 + (v).s7 + \
    (v).s8 + (v).s9 + (v).sa + (v).sb + (v).sc + (v).sd + (v).se + (v).sf)
/* Any lane set in an int16 mask: an OR tree of halves (4 vector ops; the OR of the 16 lanes
 * one by one compiled to some 30 extracts). */
inline int sp_any16(int16 m)
{
    int8 a = m.lo | m.hi;
    int4 b = a.lo | a.hi;
    int2 c = b.lo | b.hi;
    return (c.x | c.y) != 0;
}
#define SP_ANY16(m) sp_any16(m)

/* sp_pixel on 16 lanes. */
inline void sp_pixel16(__global const float* cam, float16 xc, float16 yc, float16 z, float16* pu, float16* pv)
{
    float16 iz = 1.0f / z;
    float16 xn = xc * iz;
    float16 yn = yc * iz;
    float16 r2 = xn * xn + yn * yn;
    float16 radial = 1.0f + r2 * (cam[5] + r2 * (cam[6] + r2 * cam[9]));
    float16 a1 = 2.0f * xn * yn;
    float16 xd = xn * radial + cam[7] * a1 + cam[8] * (r2 + 2.0f * xn * xn);
    float16 yd = yn * radial + cam[7] * (r2 + 2.0f * yn * yn) + cam[8] * a1;
    *pu = cam[0] * xd + cam[1] * yd + cam[2] + 0.5f;
    *pv = cam[3] * yd + cam[4] + 0.5f;
}

/* sp_in_image on 16 lanes: int16 mask. */
inline int16 sp_in_image16(__global const float* cam, float16 pu, float16 pv)
{
    return (pu >= 0.0f) & (pu < cam[25]) & (pv >= 0.0f) & (pv < cam[26]);
}

/* Pixel index (within the per-pixel arrays) of in-image lanes, 0 elsewhere; the pixel is
 * ((int)pu, (int)pv), truncation after the >= 0 test. */
inline int16 sp_pixel_index16(__global const int* ci, int16 ok, float16 pu, float16 pv, int16* ix, int16* iy)
{
    *ix = convert_int16(ok ? pu : 0.0f);
    *iy = convert_int16(ok ? pv : 0.0f);
    return ok ? ci[2] + *iy * ci[0] + *ix : 0;
}

/* Silhouette bits (0 or 1) of the lanes' pixels (ix, iy) in the bit-packed silhouettes. */
inline int16 sp_sil_bit16(__global const uint* bits, __global const int* ci, int16 ix, int16 iy)
{
    int16 widx = ci[3] + iy * ci[4] + (ix >> 5);
    uint16 w = SP_GATHER_U16(bits, widx);
    return as_int16((w >> as_uint16(ix & 31)) & 1u);
}

/* sp_colour_match on 16 lanes: int16 mask (-1 where a condition holds). */
inline int16 sp_colour_match16(float16 h, float16 s, float16 v, float16 mh, float16 ms, float16 mv,
                               float k_black, float k_colour, float k_hue, float k_sat, int printed)
{
    float16 dh = h - mh;
    dh = dh < 0.0f ? -dh : dh;
    dh = dh > 180.0f ? 360.0f - dh : dh;
    float16 ds = s - ms;
    ds = ds < 0.0f ? -ds : ds;
    int16 dark = (v < k_black) & (mv < k_black);
    int16 bright = (v > k_black) & (mv > k_black);
    int16 grey = (s < k_colour) & (ms < k_colour);
    int16 sat = (s > k_colour) & (ms > k_colour);
    int16 close = (dh < k_hue) & (ds < k_sat);
    int16 m = printed ? (sat | (grey & close)) : (grey | (sat & close));
    return dark | (bright & m);
}

/* Unpack packed pixels (common.h layout) into h (degrees), s, v. */
inline void sp_unpack16(uint16 w, float16* h, float16* s, float16* v)
{
    *h = convert_float16(w & 255u) * SP_HUE_SCALE;
    *s = convert_float16((w >> 8) & 255u) / 255.0f;
    *v = convert_float16((w >> 16) & 255u) / 255.0f;
}

/* Body-map rule (the word layout of stratapose.backends.bodymap, given by the host as the
 * build options SP_BODY_NONE, SP_BODY_PART_BITS, SP_BODY_DEPTH_UNIT), for a sample of part `part` at camera depth z: hidden when
 * the person's nearest own part there is another part, nearer by more than `margin`. */
inline int16 sp_body_hides16(uint16 w, int part, float16 z, float margin)
{
    uint16 lab = w & SP_BODY_NONE;
    float16 d = convert_float16(w >> SP_BODY_PART_BITS) * SP_BODY_DEPTH_UNIT;
    return (lab != SP_BODY_NONE) & (lab != (uint)part) & (z > d + margin);
}
