/* Random-gather throughput probe for `stratapose bench kernels` (the `limit` record).
 *
 * Launch geometry: 1D. global = n_items rounded up to a multiple of the local size (16-64);
 * work item i reads `per_item` pseudo-random silhouette bits (a 32-bit LCG seeded by i; camera
 * and pixel by multiply-shift, no division) from the same bit-packed silhouettes the overlap
 * kernel reads, and writes their count. */
#include "common.h"

__kernel void gather(__global const uint* restrict sil_bits, __global const int* restrict cami,
                     __global float* restrict out, int n_items, int per_item, int n_cameras)
{
    int i = get_global_id(0);
    if (i >= n_items) return;
    uint state = (uint)i * 747796405u + 2891336453u;
    int hits = 0;
    for (int k = 0; k < per_item; ++k) {
        state = state * 1664525u + 1013904223u;
        int c = (int)(((state >> 16) * (uint)n_cameras) >> 16);
        __global const int* ci = cami + c * SP_CAMI_STRIDE;
        int ix = (int)(((state & 0xffffu) * (uint)ci[0]) >> 16);
        state = state * 1664525u + 1013904223u;
        int iy = (int)(((state >> 16) * (uint)ci[1]) >> 16);
        hits += (int)sp_sil_bit(sil_bits, ci, ix, iy);
    }
    out[i] = (float)hits;
}
