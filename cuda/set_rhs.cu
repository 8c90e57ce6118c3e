// Step 2's right-hand side, eq. 9 (src/steps/set_rhs.rs), rows [begin, end): Laplace rows
// scale·(∇·u*)/Δt; dummy Dirichlet rows 0; Neumann and pin rows their kept value. Wall
// Dirichlet rows (p_exact at t^{n+1}) are scattered afterwards from host values.
#include "common.cuh"

template <int D>
__device__ void rhs(Sph s, const unsigned char* row_kind, const double* value, CVec3 us,
                    double* out, double dt, long begin, long end) {
    long i = begin + blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= end) return;
    switch (row_kind[i]) {
        case ROW_LAPLACE: {
            double xi[3], d = 0.0;
            pos_of<D>(s, i, xi);
            const NbRow row = nb_row(s, i);
            for (long m = 0; m < row.count; ++m) {
                long j = nb_at(s, row, m), k = row.base + m;
                double xj[3], xij[3];
                pos_of<D>(s, j, xj);
                for (int a = 0; a < D; ++a) xij[a] = xi[a] - xj[a];
                double vg = pair_vg<D>(s, k, xij);
                double dot = 0.0;
                for (int a = 0; a < D; ++a) dot += (us.c[a][j] - us.c[a][i]) * xij[a];
                d += dot * vg;
            }
            out[i] = value[i] * d / dt;
            break;
        }
        case ROW_EXACT_DIRICHLET:
            break;  // scattered by the host's values
        case ROW_DUMMY_DIRICHLET:
            out[i] = 0.0;
            break;
        default:
            out[i] = value[i];
    }
}

extern "C" __global__ void set_rhs_2d(Sph s, const unsigned char* row_kind, const double* value,
                                      CVec3 us, double* out, double dt, long begin, long end) {
    rhs<2>(s, row_kind, value, us, out, dt, begin, end);
}
extern "C" __global__ void set_rhs_3d(Sph s, const unsigned char* row_kind, const double* value,
                                      CVec3 us, double* out, double dt, long begin, long end) {
    rhs<3>(s, row_kind, value, us, out, dt, begin, end);
}

extern "C" __global__ void scatter_scalar(double* out, const unsigned* idx, const double* vals,
                                          long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k < n) out[idx[k]] = vals[k];
}

// Dirichlet wall rows of an analytic flow: p_exact(x_W, 0) times the flow's decay factor.
extern "C" __global__ void scatter_scaled(double* out, const unsigned* idx, const double* p0,
                                          double factor, long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k < n) out[idx[k]] = p0[k] * factor;
}
