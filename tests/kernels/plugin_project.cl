/* Test kernel of the public plugin header: project points through every camera.
 *
 * Launch: global (round_up(n_cameras * n_points, local),), local (local,) given by the host;
 * work item i is camera c = i / n_points, point k = i % n_points; items i >= n_cameras *
 * n_points return at once.
 * Layouts: X (3, n_points) float32 world coordinates (rows x, y, z); cam_f, cam_i, bits as in
 * stratapose_plugin.h; every output (n_cameras, n_points), C order.
 */
#include "stratapose_plugin.h"

__kernel void plugin_project(__global const float* X, const int n_points, const int n_cameras,
                             __global const float* cam_f, __global const int* cam_i,
                             __global const uint* bits,
                             __global int* ok_out, __global int* ix_out, __global int* iy_out,
                             __global int* front_out, __global float* pu_out, __global float* pv_out,
                             __global float* z_out, __global int* sil_out)
{
    int i = get_global_id(0);
    if (i >= n_cameras * n_points) return;
    int c = i / n_points;
    int k = i % n_points;
    __global const float* cam = sp_camera(cam_f, c);
    float x = X[k], y = X[n_points + k], zw = X[2 * n_points + k];
    float pu, pv, z;
    front_out[i] = sp_project_raw(cam, x, y, zw, &pu, &pv, &z);
    pu_out[i] = pu;
    pv_out[i] = pv;
    z_out[i] = z;
    int ix, iy;
    int ok = sp_project(cam, x, y, zw, &ix, &iy, &z);
    ok_out[i] = ok;
    ix_out[i] = ix;
    iy_out[i] = iy;
    sil_out[i] = ok ? (int)sp_silhouette_bit(bits, sp_camera_int(cam_i, c), ix, iy) : -1;
}
