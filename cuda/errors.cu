// The error norms against the analytic flows (src/cases.rs Flow::exact, eq. 13–19), as
// partial sums over a partition's owned fluid particles; rank 0 adds the partitions' sums
// (src/backend/mod.rs, ErrorSums): Σ|u − u_e|², Σ|u_e|², Σd², Σe², Σd, Σe, count, with
// d = p − p_e − cd and e = p_e − ce for the shifts (cd, ce) rank 0 gives every partition.
#include "common.cuh"

#define FLOW_TAYLOR_GREEN 0
#define FLOW_ANTUONO 1

struct Exact {
    int kind;
    double k, theta, phi, psi, nu, rho;
};

template <int D>
__device__ void exact(const Exact& f, const double* x, double t, double* u, double* p) {
    if (f.kind == FLOW_TAYLOR_GREEN) {
        double e = exp(-2.0 * f.nu * f.k * f.k * t);
        u[0] = cos(f.k * x[0]) * sin(f.k * x[1]) * e;
        u[1] = -sin(f.k * x[0]) * cos(f.k * x[1]) * e;
        if (D == 3) u[2] = 0.0;
        *p = -f.rho / 4.0 * (cos(2.0 * f.k * x[0]) + cos(2.0 * f.k * x[1])) * e * e;
    } else {
        double a = 4.0 * sqrt(2.0) / (3.0 * sqrt(3.0));
        double e = exp(-3.0 * f.nu * f.k * f.k * t);
        double X = x[0], Y = x[1], Z = x[D == 3 ? 2 : 0];
        auto c = [&](double P, double Q, double R) {
            return sin(f.k * P + f.theta) * cos(f.k * Q + f.phi) * sin(f.k * R + f.psi) -
                   cos(f.k * R + f.theta) * sin(f.k * P + f.phi) * sin(f.k * Q + f.psi);
        };
        u[0] = a * c(X, Y, Z) * e;
        u[1] = a * c(Y, Z, X) * e;
        if (D == 3) u[2] = a * c(Z, X, Y) * e;
        double s = 0.0;
        for (int b = 0; b < D; ++b) s += u[b] * u[b];
        *p = -f.rho / 2.0 * s;
    }
}

// Block-wide sum of NS values per thread, added atomically into out[0..NS).
#define NS 7
__device__ __forceinline__ void block_sum(double* v, double* out) {
    __shared__ double s[NS][256];
    int t = threadIdx.x;
    for (int q = 0; q < NS; ++q) s[q][t] = v[q];
    __syncthreads();
    for (int w = blockDim.x / 2; w > 0; w >>= 1) {
        if (t < w)
            for (int q = 0; q < NS; ++q) s[q][t] += s[q][t + w];
        __syncthreads();
    }
    if (t == 0)
        for (int q = 0; q < NS; ++q) atomicAdd(&out[q], s[q][0]);
}

template <int D>
__device__ void sums(Sph s, const unsigned char* kind, CVec3 u, const double* p, Exact f,
                     double t, double cd, double ce, long n, double* out) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    double v[NS] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    if (i < n && kind[i] == KIND_FLUID) {
        double x[3], ue[3], pe;
        pos_of<D>(s, i, x);
        exact<D>(f, x, t, ue, &pe);
        for (int a = 0; a < D; ++a) {
            double d = u.c[a][i] - ue[a];
            v[0] += d * d;
            v[1] += ue[a] * ue[a];
        }
        double d = p[i] - pe - cd, e = pe - ce;
        v[2] = d * d;
        v[3] = e * e;
        v[4] = d;
        v[5] = e;
        v[6] = 1.0;
    }
    block_sum(v, out);
}

extern "C" __global__ void error_sums_2d(Sph s, const unsigned char* kind, CVec3 u,
                                         const double* p, Exact f, double t, double cd,
                                         double ce, long n, double* out) {
    sums<2>(s, kind, u, p, f, t, cd, ce, n, out);
}
extern "C" __global__ void error_sums_3d(Sph s, const unsigned char* kind, CVec3 u,
                                         const double* p, Exact f, double t, double cd,
                                         double ce, long n, double* out) {
    sums<3>(s, kind, u, p, f, t, cd, ce, n, out);
}
