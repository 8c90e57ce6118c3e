#!/usr/bin/env bash
# hypre 2.32 with the Galerkin product in row blocks (rap-chunks.patch), next to the stock
# CUDA build: from build.sh's tree, one file recompiled and the library relinked into
# $OUT_DIR/libHYPRE-cuda-rapchunks.so; the tree is left stock. At run time the patch acts
# only with EISPH_RAP_CHUNKS = K > 1 in the environment (else the stock product).
#
#   bash scripts/hypre-cuda/build-rapchunks.sh [OUT_DIR]   (after build.sh; about 1 min)
#
# The patch: hypre_CSRMatrixTripleMultiplyDevice, which forms R*A*P as R*(A*P) (A*P has
# the fine level's rows: the largest array of a 3D set-up), computes (R_b*A)*P for K row
# blocks R_b of R instead, stages each block's rows in host memory and assembles the
# product on the device at the end.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-/work/hypre-cuda}
work=${WORK:-/tmp/hypre-cuda-build}
src=$work/hypre-2.32.0/src
test -f "$src/seq_mv/csr_matop_device.obj" || { echo "no build tree in $work: run build.sh (WORK=$work)" >&2; exit 1; }
cp "$src/seq_mv/csr_matop_device.c" /tmp/csr_matop_device.c.stock
(cd "$src/.." && patch -p1 < "$here/rap-chunks.patch")
cd "$src/seq_mv"
rm -f csr_matop_device.obj && make csr_matop_device.obj > /tmp/rapchunks-obj.log 2>&1
cd ../lib
link=$(make -n libHYPRE.so | grep -- '-shared' | head -1)
eval "${link/-o libHYPRE-2.32.0.so/-o libHYPRE-rapchunks.so $work/curand_compat.o}"
strip --strip-unneeded -o "$out/libHYPRE-cuda-rapchunks.so" libHYPRE-rapchunks.so
rm -f libHYPRE-rapchunks.so
# The tree back to stock.
cp /tmp/csr_matop_device.c.stock ../seq_mv/csr_matop_device.c
(cd ../seq_mv && rm -f csr_matop_device.obj && make csr_matop_device.obj > /tmp/rapchunks-obj.log 2>&1)
# (grep -c reads all its input: grep -q would end nm early, and pipefail would fail here.)
nm -D "$out/libHYPRE-cuda-rapchunks.so" | grep -c eisph_HYPRE_SetRapChunks > /dev/null
ls -la "$out/libHYPRE-cuda-rapchunks.so"
