/* Posing a block of 16 surface points (one segment per block) and viewing it from a camera.
 *
 * Point grids are laid out in blocks of 16 points of one segment (padded with invalid points,
 * valid = 0), so a block's transform is one scalar T and its points load as float16 vectors.
 */

/* Load and pose block starting at point j: X, Y, Z world points, NX, NY, NZ world normals,
 * okp the valid mask. */
#define SP_POSE_BLOCK16(grid, n_grid, valid, T, j)                                               \
    float16 px = SP_LOAD16((grid) + (j)), py = SP_LOAD16((grid) + (n_grid) + (j));             \
    float16 pz = SP_LOAD16((grid) + 2 * (n_grid) + (j));                                         \
    float16 nx = SP_LOAD16((grid) + 3 * (n_grid) + (j)), ny = SP_LOAD16((grid) + 4 * (n_grid) + (j)); \
    float16 nz = SP_LOAD16((grid) + 5 * (n_grid) + (j));                                         \
    int16 okp = SP_LOAD16((valid) + (j)) > 0.5f;                                                 \
    float16 X = SP_POSE_X(T, px, py, pz);                                                         \
    float16 Y = SP_POSE_Y(T, px, py, pz);                                                         \
    float16 Z = SP_POSE_Z(T, px, py, pz);                                                         \
    float16 NX = SP_ROT_X(T, nx, ny, nz);                                                         \
    float16 NY = SP_ROT_Y(T, nx, ny, nz);                                                         \
    float16 NZ = SP_ROT_Z(T, nx, ny, nz);

/* View of posed points from camera `cam`: nd = n . (X - centre), dd = |X - centre|^2, camera
 * depth z and shifted pixel coordinates (pu, pv); returns the in-front-and-in-image mask. */
inline int16 sp_view16(__global const float* cam, float16 X, float16 Y, float16 Z, float16 NX,
                       float16 NY, float16 NZ, float16* nd, float16* dd, float16* z,
                       float16* pu, float16* pv)
{
    float16 dx = X - cam[22];
    float16 dy = Y - cam[23];
    float16 dz = Z - cam[24];
    *nd = NX * dx + NY * dy + NZ * dz;
    *dd = dx * dx + dy * dy + dz * dz;
    *z = SP_CAM_Z(cam, X, Y, Z);
    sp_pixel16(cam, SP_CAM_X(cam, X, Y, Z), SP_CAM_Y(cam, X, Y, Z), *z, pu, pv);
    return (*z > 0.0f) & sp_in_image16(cam, *pu, *pv);
}
