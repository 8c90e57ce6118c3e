// The reductions a run needs on the device: max |u| over owned fluid and wall particles
// (for Δt; a non-finite speed gives +inf, which the host reads as a blow-up).
#include "common.cuh"

extern "C" __global__ void max_speed(const unsigned char* kind, CVec3 u, int d, long n,
                                     double* out) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    double s = 0.0;
    if (i < n && kind[i] != KIND_DUMMY) {
        for (int a = 0; a < d; ++a) s += u.c[a][i] * u.c[a][i];
        if (!isfinite(s)) s = INFINITY;
    }
    block_max(s, out);
}
