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
                double vg = pair_vg<D>(s, k, xij);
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

// A Runge–Kutta stage's blend (time.scheme; src/backend/cpu.rs, blend_step_start): on the
// fluid rows [0, n), u = keep·u0 + (1 − keep)·u, u0 the state at the start of the step;
// the largest |u − u0| over them goes to *change.
extern "C" __global__ void blend_stage(const unsigned char* kind, CVec3 u0, Vec3 u, int d,
                                       double keep, long n, double* change) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    double d2 = 0.0;
    if (i < n && kind[i] == KIND_FLUID) {
        for (int a = 0; a < d; ++a) {
            double v = keep * u0.c[a][i] + (1.0 - keep) * u.c[a][i];
            double dv = v - u0.c[a][i];
            d2 += dv * dv;
            u.c[a][i] = v;
        }
    }
    block_max(sqrt(d2), change);
}
