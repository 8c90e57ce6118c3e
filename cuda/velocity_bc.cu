// Velocity boundary conditions (src/bc.rs): wall velocities (values computed by the host
// from the BC table) scattered into u, then the dummies by eq. 11, u_D = 2u_W − u_I, or
// their exact values (also host-computed) scattered the same way.
#include "common.cuh"

extern "C" __global__ void scatter_values(Vec3 u, int d, const unsigned* idx, const double* vals,
                                          long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    long i = idx[k];
    for (int a = 0; a < d; ++a) u.c[a][i] = vals[a * n + k];
}

extern "C" __global__ void extrapolate_dummies(Vec3 u, int d, const unsigned* dummy,
                                               const unsigned* wall, const unsigned* interp,
                                               long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    long i = dummy[k], w = wall[k], s = interp[k];
    for (int a = 0; a < d; ++a) u.c[a][i] = 2.0 * u.c[a][w] - u.c[a][s];
}
