// Velocity boundary conditions (src/bc.rs): wall velocities (their t = 0 values from the BC
// table, computed by the host once, times the flow's decay factor at t) scattered into u,
// then the dummies by eq. 11, u_D = 2u_W − u_I, or their exact values (the same way).
#include "common.cuh"

// u at idx[k] = vals0[k] · factor (Flow::velocity_decay: u(x, t) = u(x, 0) · factor).
extern "C" __global__ void scatter_scaled_values(Vec3 u, int d, const unsigned* idx,
                                                 const double* vals0, double factor, long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    long i = idx[k];
    for (int a = 0; a < d; ++a) u.c[a][i] = vals0[a * n + k] * factor;
}

extern "C" __global__ void extrapolate_dummies(Vec3 u, int d, const unsigned* dummy,
                                               const unsigned* wall, const unsigned* interp,
                                               long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    long i = dummy[k], w = wall[k], s = interp[k];
    for (int a = 0; a < d; ++a) u.c[a][i] = 2.0 * u.c[a][w] - u.c[a][s];
}

// u at idx[k] += vals0[k] · factor: the pressure term of time.boundary_data = consistent,
// (Δt/ρ)∇p(x, t) = (Δt/ρ)∇p(x, 0) · Flow::pressure_decay(t).
extern "C" __global__ void scatter_add_scaled(Vec3 u, int d, const unsigned* idx,
                                              const double* vals0, double factor, long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    long i = idx[k];
    for (int a = 0; a < d; ++a) u.c[a][i] += vals0[a * n + k] * factor;
}
