#!/usr/bin/env bash
# One device call's worth of checks and timings, most important first, each bounded in
# time; everything it prints also lands in $OUT/session.log (kept if the call is cut off).
#   bash scripts/device/session.sh
set -uo pipefail
cd "$(dirname "$0")/.."
[ -d .dist ] || cd ..
log=${OUT:-/tmp}/session.log
{
  date -u
  timeout 150 bash .dist/gpu-check.sh no-bench
  echo "--- device solve"
  timeout 150 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 5 0 "fixed8 tol12"
  echo "--- kernel bench"
  source .dist/env.sh
  timeout 100 eisph bench --backend cuda --storage stored --dp2d 0.00025 \
    --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -40
  echo "--- table 2 (N = 4 under MPS)"
  timeout 50 bash .dist/table2-gpu.sh | tail -3
  python3 -c "import json;m=json.load(open('${OUT:-/tmp}/table2-metrics.json'));print('halo copies', m['halo_copies'][1])"
  echo "--- CPU hypre, 16 ranks"
  OUT=${OUT:-/tmp}/cpu timeout 120 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 5 16 ""
  date -u
} 2>&1 | tee "$log"
