// PPE assembly (src/ppe.rs, paper eq. 9 and §3.2.3), the Laplace rows: c_ij = (2/ρ) V_j G_ij,
// the diagonal Σ_j c_ij, the row scaled to a unit diagonal and its entries in ascending
// global column, value[i] = 1/diagonal (the right-hand side's scale). The boundary rows
// (1–3 entries each, from the BC table) are placed by `scatter_entries` from host values.
#include "common.cuh"

template <int D>
__device__ void laplace_rows(Sph s, const unsigned char* row_kind, const unsigned* global,
                             const long* row_start, unsigned* col, double* val, double* value,
                             double two_over_rho, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n || row_kind[i] != ROW_LAPLACE) return;
    double xi[3];
    pos_of<D>(s, i, xi);
    const long o = row_start[i];
    long m = 0;
    double diag = 0.0;
    for (long k = s.nb_start[i]; k < s.nb_start[i + 1]; ++k) {
        long j = s.nb_j[k];
        double xj[3], xij[3];
        pos_of<D>(s, j, xj);
        for (int a = 0; a < D; ++a) xij[a] = xi[a] - xj[a];
        double c = two_over_rho * pair_vg<D>(s.vg, k, xij, s.vol, s.h, s.alpha, s.scale);
        diag += c;
        col[o + m] = global ? global[j] : (unsigned)j;
        val[o + m] = -c;
        ++m;
    }
    col[o + m] = global ? global[i] : (unsigned)i;
    val[o + m] = diag;
    ++m;
    double sc = 1.0 / diag;
    for (long t = 0; t < m; ++t) val[o + t] *= sc;
    // Insertion sort by column (columns are distinct; a row is short).
    for (long t = 1; t < m; ++t) {
        unsigned c = col[o + t];
        double v = val[o + t];
        long u = t - 1;
        while (u >= 0 && col[o + u] > c) {
            col[o + u + 1] = col[o + u];
            val[o + u + 1] = val[o + u];
            --u;
        }
        col[o + u + 1] = c;
        val[o + u + 1] = v;
    }
    value[i] = sc;
}

extern "C" __global__ void ppe_laplace_2d(Sph s, const unsigned char* row_kind,
                                          const unsigned* global, const long* row_start,
                                          unsigned* col, double* val, double* value,
                                          double two_over_rho, long n) {
    laplace_rows<2>(s, row_kind, global, row_start, col, val, value, two_over_rho, n);
}
extern "C" __global__ void ppe_laplace_3d(Sph s, const unsigned char* row_kind,
                                          const unsigned* global, const long* row_start,
                                          unsigned* col, double* val, double* value,
                                          double two_over_rho, long n) {
    laplace_rows<3>(s, row_kind, global, row_start, col, val, value, two_over_rho, n);
}

// The boundary rows' entries, each at its CSR index.
extern "C" __global__ void scatter_entries(unsigned* col, double* val, const unsigned long* at,
                                           const unsigned* c, const double* v, long n) {
    long k = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (k >= n) return;
    col[at[k]] = c[k];
    val[at[k]] = v[k];
}

// hypre's device assembly arrays (HYPRE_IJMatrixSetValues2) from the CSR row pointers:
// each row's entry count, global index and first entry's offset, as HYPRE_Int.
extern "C" __global__ void hypre_rows(const long* row_start, int first, int* ncols, int* rows,
                                      int* row_index, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    ncols[i] = (int)(row_start[i + 1] - row_start[i]);
    rows[i] = first + (int)i;
    row_index[i] = (int)row_start[i];
}
