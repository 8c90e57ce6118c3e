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
    const NbRow row = nb_row(s, i);
    for (long q = 0; q < row.count; ++q) {
        long j = nb_at(s, row, q), k = row.base + q;
        double xj[3], xij[3];
        pos_of<D>(s, j, xj);
        for (int a = 0; a < D; ++a) xij[a] = xi[a] - xj[a];
        double c = two_over_rho * pair_vg<D>(s, k, xij);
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

// ---- Direct ParCSR assembly (solver.assembly = direct): the exported CSR (global columns)
// split into hypre's diag block (local columns, the diagonal first, then ascending) and
// offd block (columns numbered by the sorted col_map_offd), as hypre's own device IJ
// assembly leaves them, written straight into the arrays hypre allocated.

// Per row: entries in the diag block (columns first..last) and outside it; a row without
// its diagonal entry counts into *missing.
extern "C" __global__ void split_count(const long* row_start, const unsigned* col, long first,
                                       long last, int* diag_n, int* offd_n, int* missing,
                                       long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    int d = 0, o = 0, has = 0;
    for (long k = row_start[i]; k < row_start[i + 1]; ++k) {
        long c = col[k];
        if (c >= first && c <= last) {
            ++d;
            has |= (c == first + i);
        } else {
            ++o;
        }
    }
    diag_n[i] = d;
    offd_n[i] = o;
    if (!has) atomicAdd(missing, 1);
}

// Exclusive scan of a[0..n) in chunks of blockDim.x * per elements, a block a chunk; each
// chunk's total goes to sums[block] (sums may be null for a single chunk).
extern "C" __global__ void scan_chunks(int* a, long n, int* sums, long per) {
    __shared__ int s[256];
    const int t = threadIdx.x;
    const long base = (blockIdx.x * (long)blockDim.x + t) * per;
    int own = 0;
    for (long k = 0; k < per && base + k < n; ++k) own += a[base + k];
    s[t] = own;
    __syncthreads();
    // Inclusive Hillis–Steele scan of the threads' totals.
    for (int w = 1; w < blockDim.x; w <<= 1) {
        int v = t >= w ? s[t - w] : 0;
        __syncthreads();
        s[t] += v;
        __syncthreads();
    }
    int run = s[t] - own;
    for (long k = 0; k < per && base + k < n; ++k) {
        int v = a[base + k];
        a[base + k] = run;
        run += v;
    }
    if (sums && t == blockDim.x - 1) sums[blockIdx.x] = s[t];
}

// Add each chunk's offset (the scanned chunk totals) to its elements.
extern "C" __global__ void scan_add(int* a, long n, const int* sums, long chunk) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    a[i] += sums[i / chunk];
}

// The offd entries' global columns, each row's at its offd offset.
extern "C" __global__ void offd_cols(const long* row_start, const unsigned* col, long first,
                                     long last, const int* offd_at, int* out, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    int o = offd_at[i];
    for (long k = row_start[i]; k < row_start[i + 1]; ++k) {
        long c = col[k];
        if (c < first || c > last) out[o++] = (int)c;
    }
}

// The offd column of global column c: its index in the sorted col_map (m columns).
__device__ inline int offd_slot(const int* col_map, int m, long c) {
    int lo = 0, hi = m - 1;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (col_map[mid] < c) lo = mid + 1; else hi = mid;
    }
    return lo;
}

// Row i's entries outside the diag block, in the row's order, to hypre's offd block from
// slot o (split_fill and split_offd_out).
__device__ inline void offd_out_row(const long* row_start, const unsigned* col,
                                    const double* val, long first, long last,
                                    const int* col_map, int m, long i, int o, int* oj,
                                    double* oa) {
    for (long k = row_start[i]; k < row_start[i + 1]; ++k) {
        long c = col[k];
        if (c >= first && c <= last) continue;
        oj[o] = offd_slot(col_map, m, c);
        oa[o++] = val[k];
    }
}

// hypre's diag and offd arrays from the row offsets scanned above (n + 1 each) and the
// sorted col_map_offd (m global columns).
extern "C" __global__ void split_fill(const long* row_start, const unsigned* col,
                                      const double* val, long first, long last,
                                      const int* diag_at, const int* offd_at,
                                      const int* col_map, int m, int* di, int* dj, double* da,
                                      int* oi, int* oj, double* oa, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i > n) return;
    di[i] = diag_at[i];
    oi[i] = offd_at[i];
    if (i == n) return;
    int d = diag_at[i];
    // The diagonal first (hypre's smoothers read it there), then the row's order.
    for (long k = row_start[i]; k < row_start[i + 1]; ++k) {
        if ((long)col[k] == first + i) {
            dj[d] = (int)i;
            da[d++] = val[k];
        }
    }
    for (long k = row_start[i]; k < row_start[i + 1]; ++k) {
        long c = col[k];
        if (c == first + i || c < first || c > last) continue;
        dj[d] = (int)(c - first);
        da[d++] = val[k];
    }
    offd_out_row(row_start, col, val, first, last, col_map, m, i, offd_at[i], oj, oa);
}

// In-place assembly (`solver.assembly = in_place`): hypre's diag block is the exported
// arrays themselves, rewritten in three passes.
// 1. hypre's row offsets (n + 1 each) and offd block, from the rows as exported (global
//    columns): split_fill without the diag block.
extern "C" __global__ void split_offd_out(const long* row_start, const unsigned* col,
                                          const double* val, long first, long last,
                                          const int* diag_at, const int* offd_at,
                                          const int* col_map, int m, int* di, int* oi,
                                          int* oj, double* oa, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i > n) return;
    di[i] = diag_at[i];
    oi[i] = offd_at[i];
    if (i == n) return;
    offd_out_row(row_start, col, val, first, last, col_map, m, i, offd_at[i], oj, oa);
}

// 2. Each row in its own segment: the diagonal first, then the row's other diag-block
//    entries in their order with local columns (split_fill's order, so the same matrix
//    to the bit); its offd entries (already copied out) are overwritten or left behind.
extern "C" __global__ void diag_in_place(const long* row_start, unsigned* col, double* val,
                                         long first, long last, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    const long s = row_start[i], e = row_start[i + 1];
    long kd = s;
    while (kd < e && (long)col[kd] != first + i) ++kd;
    if (kd == e) return;  // split_count has reported the row
    const double vd = val[kd];
    for (long k = kd; k > s; --k) {
        col[k] = col[k - 1];
        val[k] = val[k - 1];
    }
    col[s] = (unsigned)i;
    val[s] = vd;
    long w = s + 1;
    for (long k = s + 1; k < e; ++k) {
        long c = col[k];
        if (c >= first && c <= last) {
            col[w] = (unsigned)(c - first);
            val[w++] = val[k];
        }
    }
}

// 3. Rows [r0, r1) moved from their segments (at row_start) to their diag-block offsets
//    (diag_at, never after row_start) by way of a scratch buffer: here into the scratch,
//    at diag_at - diag_at[r0]; the caller copies it to diag_at[r0] after.
extern "C" __global__ void diag_gather(const long* row_start, const int* diag_at,
                                       const unsigned* col, const double* val, long r0,
                                       long r1, unsigned* tcol, double* tval) {
    long i = r0 + blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= r1) return;
    const long base = diag_at[r0], s = row_start[i];
    for (long k = diag_at[i]; k < diag_at[i + 1]; ++k) {
        tcol[k - base] = col[s + (k - diag_at[i])];
        tval[k - base] = val[s + (k - diag_at[i])];
    }
}

// The scratch copied back (n entries).
extern "C" __global__ void diag_scatter(const unsigned* tcol, const double* tval,
                                        unsigned* col, double* val, long n) {
    long i = blockIdx.x * (long)blockDim.x + threadIdx.x;
    if (i >= n) return;
    col[i] = tcol[i];
    val[i] = tval[i];
}
