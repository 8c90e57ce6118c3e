// Step 1, eq. 8: u*_i = u_i + (ν∇²u_i − (u_i·∇)u_i) Δt on the fluid rows [begin, end)
// (src/steps/intermediate_velocity.rs).
#include "common.cuh"

template <int D>
__device__ void iv(Sph s, const unsigned char* kind, CVec3 u, Vec3 us, double nu, double dt,
                   long begin, long end) {
    long i = begin + blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= end || kind[i] != KIND_FLUID) return;
    double xi[3], ui[3], lap[3] = {0, 0, 0}, grad[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    pos_of<D>(s, i, xi);
    for (int a = 0; a < D; ++a) ui[a] = u.c[a][i];
    const NbRow row = nb_row(s, i);
    for (long m = 0; m < row.count; ++m) {
        long j = nb_at(s, row, m), k = row.base + m;
        double xj[3], xij[3];
        pos_of<D>(s, j, xj);
        for (int a = 0; a < D; ++a) xij[a] = xi[a] - xj[a];
        double vg = pair_vg<D>(s, k, xij);
        for (int c = 0; c < D; ++c) {
            double duc = u.c[c][j] - ui[c];
            lap[c] -= 2.0 * vg * duc;
            double g = duc * vg;
            for (int e = 0; e < D; ++e) grad[c][e] += g * xij[e];
        }
    }
    for (int c = 0; c < D; ++c) {
        double adv = 0.0;
        for (int e = 0; e < D; ++e) adv += ui[e] * grad[c][e];
        us.c[c][i] = ui[c] + (nu * lap[c] - adv) * dt;
    }
}

extern "C" __global__ void intermediate_velocity_2d(Sph s, const unsigned char* kind, CVec3 u,
                                                    Vec3 us, double nu, double dt, long begin,
                                                    long end) {
    iv<2>(s, kind, u, us, nu, dt, begin, end);
}
extern "C" __global__ void intermediate_velocity_3d(Sph s, const unsigned char* kind, CVec3 u,
                                                    Vec3 us, double nu, double dt, long begin,
                                                    long end) {
    iv<3>(s, kind, u, us, nu, dt, begin, end);
}
