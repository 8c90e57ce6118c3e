#!/usr/bin/env bash
# The block logic of rap-chunks.patch checked on the CPU: the patch's function, taken from
# the patch file with its device calls turned into host ones (Debian's CPU hypre), computes
# R*A*P in K row blocks for random sparse matrices and every K from 1 to 9 (more blocks
# than rows included), against hypre's R*(A*P); prints the largest difference and exits 1
# if any exceeds 1e-12 or a block's rows are lost. No GPU needed:
#   bash scripts/hypre-cuda/test-rapchunks.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The added function, host form.
awk '/^\+static hypre_CSRMatrix\*/{f=1} f && /^\+/{print substr($0, 2)} f && /^\+}$/{exit}' \
  "$here/rap-chunks.patch" |
  sed -e 's/hypre_CSRMatrixMultiplyDevice/hypre_CSRMatrixMultiply/g' \
      -e 's/HYPRE_MEMORY_DEVICE/HYPRE_MEMORY_HOST/g' \
      -e 's/hypre_ForceSyncComputeStream(hypre_handle());//' > "$tmp/chunked.c"
grep -q "hypre_CSRMatrixTripleMultiplyChunkedDevice" "$tmp/chunked.c"
cat > "$tmp/test.c" <<'C'
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include "_hypre_utilities.h"
#include "seq_mv.h"
#include "chunked.c"

/* A random m x n CSR matrix, about d entries a row (some rows empty). */
static hypre_CSRMatrix *rnd(int m, int n, int d, unsigned *s) {
  int *ia = hypre_CTAlloc(int, m + 1, HYPRE_MEMORY_HOST), nnz = 0, i, k;
  int *ja = hypre_CTAlloc(int, m * d + 1, HYPRE_MEMORY_HOST);
  double *a = hypre_CTAlloc(double, m * d + 1, HYPRE_MEMORY_HOST);
  for (i = 0; i < m; i++) {
    int used[512] = {0}, r = (*s = *s * 1103515245u + 12345u) >> 16;
    int len = (r % 7 == 0) ? 0 : 1 + r % d;
    for (k = 0; k < len; k++) {
      int c = (int)((*s = *s * 1103515245u + 12345u) >> 8) % n;
      if (used[c]) continue;
      used[c] = 1; ja[nnz] = c;
      a[nnz++] = ((int)((*s = *s * 1103515245u + 12345u) >> 10) % 2001 - 1000) / 250.0;
    }
    ia[i + 1] = nnz;
  }
  hypre_CSRMatrix *M = hypre_CSRMatrixCreate(m, n, nnz);
  hypre_CSRMatrixI(M) = ia; hypre_CSRMatrixJ(M) = ja; hypre_CSRMatrixData(M) = a;
  hypre_CSRMatrixMemoryLocation(M) = HYPRE_MEMORY_HOST;
  return M;
}

static void dense(hypre_CSRMatrix *M, double *D) {
  int m = hypre_CSRMatrixNumRows(M), n = hypre_CSRMatrixNumCols(M), i, k;
  for (i = 0; i < m * n; i++) D[i] = 0.0;
  for (i = 0; i < m; i++)
    for (k = hypre_CSRMatrixI(M)[i]; k < hypre_CSRMatrixI(M)[i + 1]; k++)
      D[i * n + hypre_CSRMatrixJ(M)[k]] += hypre_CSRMatrixData(M)[k];
}

int main(void) {
  unsigned s = 7;
  double worst = 0.0;
  int t, K, bad = 0;
  for (t = 0; t < 20; t++) {
    int nc = 1 + t % 9 + t, nf = 5 * nc + t;
    hypre_CSRMatrix *R = rnd(nc, nf, 9, &s), *A = rnd(nf, nf, 12, &s), *P = rnd(nf, nc, 4, &s);
    hypre_CSRMatrix *AP = hypre_CSRMatrixMultiply(A, P), *ref = hypre_CSRMatrixMultiply(R, AP);
    double *Dr = malloc(sizeof(double) * nc * nc), *Dc = malloc(sizeof(double) * nc * nc);
    dense(ref, Dr);
    for (K = 1; K <= 9; K++) {
      if (K > nc) continue;
      hypre_CSRMatrix *C = hypre_CSRMatrixTripleMultiplyChunkedDevice(R, A, P, K);
      int i;
      if (hypre_CSRMatrixNumRows(C) != nc || hypre_CSRMatrixNumCols(C) != nc ||
          hypre_CSRMatrixI(C)[nc] != hypre_CSRMatrixNumNonzeros(C)) bad = 1;
      dense(C, Dc);
      for (i = 0; i < nc * nc; i++) {
        double e = fabs(Dc[i] - Dr[i]) / (1.0 + fabs(Dr[i]));
        if (e > worst) worst = e;
      }
      hypre_CSRMatrixDestroy(C);
    }
    free(Dr); free(Dc);
    hypre_CSRMatrixDestroy(AP); hypre_CSRMatrixDestroy(ref);
    hypre_CSRMatrixDestroy(R); hypre_CSRMatrixDestroy(A); hypre_CSRMatrixDestroy(P);
  }
  printf("rap-chunks on the CPU: largest relative difference %.3e over 20 products, K = 1..9%s\n",
         worst, bad ? "; a product's shape or row offsets were wrong" : "");
  return (worst > 1e-12 || bad) ? 1 : 0;
}
C
mpicc -O1 -I/usr/include/hypre -I"$tmp" "$tmp/test.c" -o "$tmp/test" -lHYPRE -lm
"$tmp/test"
