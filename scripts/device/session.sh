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
  timeout 70 bash .dist/gpu-check.sh no-bench
  echo "--- device solve"
  timeout 90 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 5 0 fixed8
  echo "--- kernel bench"
  source .dist/env.sh
  timeout 50 eisph bench --backend cuda --storage stored --dp2d 0.00025 \
    --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -40
  date -u
} 2>&1 | tee "$log"
