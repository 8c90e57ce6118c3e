// Shared by every eisph kernel: particle kinds, PPE row kinds, the quintic Wendland G(r),
// and a max-reduction on non-negative doubles. The formulas mirror the CPU reference
// (src/kernel.rs, src/steps/*.rs) term by term, in double precision.
#pragma once

#define KIND_FLUID 0
#define KIND_WALL 1
#define KIND_DUMMY 2

#define ROW_LAPLACE 0
#define ROW_EXACT_DIRICHLET 1
#define ROW_DUMMY_DIRICHLET 2
#define ROW_DUMMY_NEUMANN 3
#define ROW_PIN 4
// Rows of the polynomial wall closure and the manufactured flow: the CUDA backend refuses
// both, so no kernel reads this code.
#define ROW_DUMMY_MOMENTUM 5

// Up to 3 components; 2D kernels leave the third null.
struct Vec3 {
    double* c[3];
};
struct CVec3 {
    const double* c[3];
};

// Kernel G(r) = W'(r)/r for the quintic Wendland kernel (src/kernel.rs).
__device__ __forceinline__ double wendland_g(double r, double h, double alpha) {
    double q = r / h;
    if (q >= 2.0) return 0.0;
    double t = 1.0 - 0.5 * q;
    return -5.0 * alpha * t * t * t / (h * h);
}

// Max of non-negative doubles through their bit patterns (ordered like the values).
__device__ __forceinline__ void atomic_max_nonneg(double* addr, double v) {
    atomicMax((unsigned long long*)addr, (unsigned long long)__double_as_longlong(v));
}

// Block-wide max into *out (non-negative values; NaN is carried as +inf bits' neighbour).
__device__ __forceinline__ void block_max(double v, double* out) {
    __shared__ double s[256];
    int t = threadIdx.x;
    s[t] = v;
    __syncthreads();
    for (int w = blockDim.x / 2; w > 0; w >>= 1) {
        if (t < w) s[t] = fmax(s[t], s[t + w]);
        __syncthreads();
    }
    if (t == 0) atomic_max_nonneg(out, s[0]);
}

// Geometry of the operators, passed by value. Neighbour lists (src/neighbours.rs): with
// `nb_slot` null, row i is nb_j[nb_start[i] .. nb_start[i + 1]] (pair index k for stored
// coefficients); otherwise nb_slot[i] is NB_STENCIL (row i is i + stencil[m], m <
// stencil_len: the lattice's common rows, nothing stored for them) or the index r of an
// explicit row nb_j[nb_start[r] .. nb_start[r + 1]].
struct Sph {
    const double* pos0;
    const double* pos1;
    const double* pos2;
    const long* nb_start;
    const unsigned* nb_j;
    const double* vg;  // null: recompute from positions
    double vol, h, alpha;
    double c0;  // the pair weight p = c0 + c1 s² + c2 Σ s_a⁴, s = x_ij/dp
    const unsigned* nb_slot;
    const long* stencil;
    long stencil_len;
    double c1, c2, inv_dp2;
};

// V_j G_ij p_ij of pair k (row i, neighbour j): stored, or recomputed from positions
// (src/operators.rs, Sph::coefficient and PairWeight::at).
template <int D>
__device__ __forceinline__ double pair_vg(const Sph& s, long k, const double* xij) {
    if (s.vg) return s.vg[k];
    double r2 = 0.0, s2 = 0.0, s4 = 0.0;
    for (int a = 0; a < D; ++a) {
        r2 += xij[a] * xij[a];
        double q = xij[a] * xij[a] * s.inv_dp2;
        s2 += q;
        s4 += q * q;
    }
    return s.vol * wendland_g(sqrt(r2), s.h, s.alpha) * (s.c0 + s.c1 * s2 + s.c2 * s4);
}

#define NB_STENCIL 0xffffffffu

// Row i's neighbours: where they start (i itself for a stencil row), how many, and
// whether they are the stencil.
struct NbRow {
    long base;
    long count;
    bool stencil;
};

__device__ __forceinline__ NbRow nb_row(const Sph& s, long i) {
    long r = i;
    if (s.nb_slot) {
        unsigned slot = s.nb_slot[i];
        if (slot == NB_STENCIL) return {i, s.stencil_len, true};
        r = slot;
    }
    return {s.nb_start[r], s.nb_start[r + 1] - s.nb_start[r], false};
}

// Neighbour m of a row from nb_row. Its pair index (stored coefficients, which come only
// with explicit rows) is row.base + m.
__device__ __forceinline__ long nb_at(const Sph& s, const NbRow& row, long m) {
    return row.stencil ? row.base + s.stencil[m] : (long)s.nb_j[row.base + m];
}

template <int D>
__device__ __forceinline__ void pos_of(const Sph& s, long i, double* x) {
    x[0] = s.pos0[i];
    if (D > 1) x[1] = s.pos1[i];
    if (D > 2) x[2] = s.pos2[i];
}
