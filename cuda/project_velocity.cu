// Step 3, eq. 10: u^{n+1}_i = u*_i − (∇p_i/ρ − g) Δt on fluid rows, u = u* on the others
// (src/steps/project_velocity.rs), rows [begin, end); the largest |u^{n+1} − uⁿ| over the
// fluid rows goes to *change.
#include "common.cuh"

template <int D>
__device__ void pv(Sph s, const unsigned char* kind, const double* p, CVec3 us, Vec3 u,
                   double rho, double g0, double g1, double g2, double dt, long begin, long end,
                   double* change) {
    long i = begin + blockIdx.x * (long)blockDim.x + threadIdx.x;
    double d2 = 0.0;
    if (i < end) {
        if (kind[i] == KIND_FLUID) {
            double xi[3], gp[3] = {0, 0, 0}, g[3] = {g0, g1, g2};
            pos_of<D>(s, i, xi);
            const NbRow row = nb_row(s, i);
            for (long m = 0; m < row.count; ++m) {
                long j = nb_at(s, row, m), k = row.base + m;
                double xj[3], xij[3];
                pos_of<D>(s, j, xj);
                for (int a = 0; a < D; ++a) xij[a] = xi[a] - xj[a];
                double vg = pair_vg<D>(s.vg, k, xij, s.vol, s.h, s.alpha, s.scale);
                double dp = (p[j] - p[i]) * vg;
                for (int a = 0; a < D; ++a) gp[a] += dp * xij[a];
            }
            for (int a = 0; a < D; ++a) {
                double v = us.c[a][i] - (gp[a] / rho - g[a]) * dt;
                double dv = v - u.c[a][i];
                d2 += dv * dv;
                u.c[a][i] = v;
            }
        } else {
            for (int a = 0; a < D; ++a) u.c[a][i] = us.c[a][i];
        }
    }
    block_max(sqrt(d2), change);
}

extern "C" __global__ void project_velocity_2d(Sph s, const unsigned char* kind, const double* p,
                                               CVec3 us, Vec3 u, double rho, double g0,
                                               double g1, double g2, double dt, long begin,
                                               long end, double* change) {
    pv<2>(s, kind, p, us, u, rho, g0, g1, g2, dt, begin, end, change);
}
extern "C" __global__ void project_velocity_3d(Sph s, const unsigned char* kind, const double* p,
                                               CVec3 us, Vec3 u, double rho, double g0,
                                               double g1, double g2, double dt, long begin,
                                               long end, double* change) {
    pv<3>(s, kind, p, us, u, rho, g0, g1, g2, dt, begin, end, change);
}
