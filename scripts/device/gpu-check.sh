#!/usr/bin/env bash
# The whole GPU check on the GPU machine, from the repository root after
# scripts/device/pack.sh here and `carry: [".dist"]`: the CUDA tests (CUDA against CPU,
# N = 1 and 4 under MPS), then the kernel benchmark. Prints a summary last.
set -uo pipefail
source "$(dirname "$0")/env.sh"
export EISPH_BIN=$PWD/.dist/bin/eisph EISPH_REPO=$PWD
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
# The whole output kept in $OUT/test-cuda.log; printed: the comparisons (at most 40 lines),
# then every test's verdict and the summary, never cut.
log=${OUT:-/tmp}/test-cuda.log
bash scripts/mps-run.sh .dist/bin/test-cuda --nocapture --test-threads 1 > "$log" 2>&1
rc=$?
grep -E "N = |iterations direct|skipped|panicked|error" "$log" | head -40
grep -E "^test .*(ok|FAILED|ignored)$|test result|^failures:|^    cuda_" "$log"
echo "test-cuda: rc $rc"
# Kernel performance: 2D 16.06 M and 3D 4.33 M particles (stored coefficients).
if [ "${1:-}" != "no-bench" ]; then
  eisph bench --backend cuda --storage stored --dp2d 0.00025 --dp3d 0.00641025641025641 \
    --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -40
fi
