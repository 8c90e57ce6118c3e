#!/usr/bin/env bash
# One device call's worth of checks and timings, most important first, each bounded in
# time; everything it prints also lands in $OUT/session.log (kept if the call is cut off).
#   bash .dist/session.sh A    the GPU check (tests), the memory-peak steps, capacity
#   bash .dist/session.sh B    the device-solve test, the SpGEMM's part in the set-up spike,
#                              the kernel bench, 2D capacity
#   bash .dist/session.sh F    the kernel bench small (both cases), then 2D 16 M
#   bash .dist/session.sh E [with-capacity]    the kernel bench (then 3D capacity)
#   bash .dist/session.sh D    the solve speeds (GPU with 8 iterations and to 1e-12, 16 CPU
#                              ranks with 8), then the 3D cavity as far as time allows
#   bash .dist/session.sh C    the 3D cavity at Re 1000 to t = 30 (issue 6)
#   bash .dist/session.sh R    the 3D cavity resumed from its carried run directory
#                              (.dist/resume/ldc3d-re1000-dp0.015625-np1-device)
#   bash .dist/session.sh I    H without the cavity, the sweep to dp 0.0025 (a shorter call)
#   bash .dist/session.sh M    the GPU check (tests), the memory timeline with aggressive coarsening against without
#                              (2D 4.0 M, 3D 1.2 M), then 2D capacity with it (3 GiB)
#   bash .dist/session.sh P    the GPU check, the memory timeline with GMRES's vectors after
#                              the AMG set-up and the SPH state on the host during it, then
#                              capacity with it (3 GiB; 8 GiB with restart 5; 2D and 3D)
#   bash .dist/session.sh S    the kernel bench with recomputed coefficients, this binary
#                              (stencil lists) and .dist/bin/eisph-old (explicit), then the
#                              GPU solve's speed with the memory-lean settings
#   bash .dist/session.sh V    the GPU check (tests), then the memory-lean GPU solve's speed
#   bash .dist/session.sh W    the device-solve test (the matrix in place), the memory
#                              timeline with it (traced)
#   bash .dist/session.sh Y    the memory timeline (in place, aggressive; traced), then X
#   bash .dist/session.sh Z    the GPU check, 3D capacity with Pmax 2 (8 GiB), 2D at 16 GiB
#   bash .dist/session.sh Q    3D capacity with Pmax 2 (8 GiB), then the GPU check
#   bash .dist/session.sh Q2   the memory timeline traced (2D and 3D, in place, Pmax 2), then
#                              3D capacity with Pmax 3
#   bash .dist/session.sh K    the memory timeline (in place, traced) with stock hypre and
#                              with the Galerkin product in 8 row blocks (rap-chunks.patch:
#                              the same iterations expected), 3D capacity with it, the GPU check
#   bash .dist/session.sh L    the small GPU solve per knob (latency.sh), then the GPU sweep
#                              points again (the keep_transpose fix of the ninth session)
#   bash .dist/session.sh K2   the GPU check, 3D capacity with aggressive coarsening and 8 row
#                              blocks, the memory-lean GPU solve's speed stock and with them
#   bash .dist/session.sh X    capacity with the matrix in place (8 GiB, restart 5)
#   bash .dist/session.sh T    the GPU check, then the memory timeline (parked) with hypre's
#                              allocations traced by caller (cuda-alloc-trace.c)
#   bash .dist/session.sh G    the kernel bench small, then full (2D 16 M, 3D 4.3 M), then
#                              3D capacity with hypre's SpGEMM (3 GiB)
#   bash .dist/session.sh H    the 3D cavity's last steps from its checkpoint (carried as for
#                              R), the solve speeds (as D), the speed–accuracy sweep of the
#                              GPU solve, 2D Taylor–Green (merged here with the CPU one)
set -uo pipefail
cd "$(dirname "$0")/.."
[ -d .dist ] || cd ..
part=${1:-A}
# The speed-accuracy sweep of tgv2d with the GPU solve (h/dp = sqrt 2, 1e-6 and 1e-12):
# gpu_sweep TIMEOUT_S DP_LIST; its log and files land in $OUT (the tables kept point by
# point if the time runs out).
gpu_sweep() {
  ( source .dist/env.sh
    timeout "$1" eisph sweep profiles/tgv2d.json --dp "$2" \
      --h-over-dp 1.4142135623730951 --tolerance 1e-6,1e-12 --backend cuda-hypre \
      --out /tmp/sweep-gpu > "${OUT:-/tmp}/sweep-gpu.log" 2>&1
    echo "sweep: rc $?"; tail -3 "${OUT:-/tmp}/sweep-gpu.log"
    mkdir -p "${OUT:-/tmp}/sweep-gpu" && cp /tmp/sweep-gpu/sweep.* "${OUT:-/tmp}/sweep-gpu/" 2>/dev/null
    cat /tmp/sweep-gpu/sweep.md 2>/dev/null )
}
log=${OUT:-/tmp}/session-$part.log
{
  date -u
  case $part in
    A)
      timeout 150 bash .dist/gpu-check.sh no-bench
      echo "--- memory steps"
      timeout 200 bash .dist/memory-steps.sh 0.0005 3 0.01
      echo "--- capacity"
      timeout 240 bash .dist/capacity.sh 4 "2 3"
      ;;
    B)
      source .dist/env.sh
      export EISPH_BIN=$PWD/.dist/bin/eisph EISPH_REPO=$PWD
      timeout 45 bash scripts/mps-run.sh .dist/bin/test-cuda cuda_hypre --nocapture 2>&1 \
        | grep -E "N = |test result|panicked"
      echo "--- memory: the SpGEMM's part in the set-up spike"
      STEPS_LIST="recomputed hypre-spgemm" timeout 75 bash .dist/memory-steps.sh 0.0005 3 0.01
      echo "--- kernel bench"
      timeout 200 eisph bench --backend cuda --storage stored --dp2d 0.00025 \
        --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -45
      echo "--- capacity"
      timeout 85 bash .dist/capacity.sh 3 2
      ;;
    F)
      source .dist/env.sh
      echo "--- kernel bench, small (both cases run through)"
      timeout 40 eisph bench --backend cuda --storage stored --dp2d 0.001 --dp3d 0.01 \
        --repeats 3 2>&1 | tail -30
      echo "--- kernel bench 2D 16 M"
      timeout 150 eisph bench --backend cuda --storage stored --dp2d 0.00025 --cases 2d \
        --repeats 5 --json "${OUT:-/tmp}/bench-cuda-2d.json" 2>&1 | tail -25
      ;;
    E)
      source .dist/env.sh
      echo "--- kernel bench"
      timeout 200 eisph bench --backend cuda --storage stored --dp2d 0.00025 \
        --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -45
      [ "${2:-}" = with-capacity ] && { echo "--- capacity 3D"; timeout 100 bash .dist/capacity.sh 3 3; }
      ;;
    D)
      echo "--- solve speed"
      timeout 280 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 4 16 "fixed8 tol12"
      echo "--- 3D cavity"
      SOLVE=device LIMIT_S=280 timeout 300 bash .dist/cavity3d.sh 0.015625 1 30
      ;;
    R)
      RESUME=.dist/resume/ldc3d-re1000-dp0.015625-np1-device SOLVE=device LIMIT_S=560 \
        timeout 580 bash .dist/cavity3d.sh 0.015625 1 30
      ;;
    M)
      timeout 150 bash .dist/gpu-check.sh no-bench
      echo "--- memory: aggressive coarsening"
      STEPS_LIST="hypre-spgemm aggressive" timeout 90 bash .dist/memory-steps.sh 0.0005 3 0.01
      echo "--- capacity 2D, aggressive coarsening"
      AGGRESSIVE=1 timeout 85 bash .dist/capacity.sh 3 2
      ;;
    P)
      timeout 150 bash .dist/gpu-check.sh no-bench
      echo "--- memory: Krylov vectors after the AMG set-up, SPH state parked, aggressive"
      STEPS_LIST="hypre-spgemm park aggressive" timeout 120 bash .dist/memory-steps.sh 0.0005 3 0.01
      echo "--- capacity 3 GiB, SPH state parked during the set-up"
      timeout 190 bash .dist/capacity.sh 3 "2 3"
      source .dist/env.sh
      echo "--- the backend's device memory with recomputed coefficients (stencil lists)"
      timeout 40 eisph bench --backend cuda --storage recomputed --dp2d 0.001 --dp3d 0.01 \
        --repeats 3 2>&1 | grep -iE "particles|B a particle|bytes|device" | head -12
      echo "--- capacity 8 GiB, GMRES restart 5"
      RESTART=5 SUFFIX=-8gib CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 2
      RESTART=5 SUFFIX=-8gib CAP_TIMEOUT=170 timeout 180 bash .dist/capacity.sh 8 3
      ;;
    S)
      source .dist/env.sh
      for b in eisph .dist/bin/eisph-old; do
        echo "--- kernel bench, recomputed coefficients: $b"
        timeout 150 $b bench --backend cuda --storage recomputed --dp2d 0.00025 \
          --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-recomputed-$(basename $b).json" 2>&1 | tail -22
      done
      echo "--- the GPU solve with the memory-lean settings, 8 iterations"
      LEAN=1 timeout 170 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 7 0 fixed8
      ;;
    T)
      timeout 110 bash .dist/gpu-check.sh no-bench
      echo "--- who holds hypre's device memory: the memory timeline with the allocation tracer"
      TRACE=1 STEPS_LIST="park" timeout 150 bash .dist/memory-steps.sh 0.0005 3 0.01
      ;;
    W)
      source .dist/env.sh
      export EISPH_BIN=$PWD/.dist/bin/eisph EISPH_REPO=$PWD
      timeout 80 bash scripts/mps-run.sh .dist/bin/test-cuda cuda_hypre --nocapture 2>&1 \
        | grep -E "N = |test result|panicked" | tee /tmp/w-test.log
      echo "--- the memory timeline, the matrix lent in place, hypre's allocations traced"
      TRACE=1 STEPS_LIST="park in-place" timeout 170 bash .dist/memory-steps.sh 0.0005 3 0.01
      ;;
    Y)
      echo "--- the memory timeline: lists without the zero pairs at 2h, transposes as asked, traced"
      TRACE=1 STEPS_LIST="in-place aggressive" timeout 120 bash .dist/memory-steps.sh 0.0005 3 0.01
      echo "--- capacity 8 GiB, restart 5, the matrix in place"
      RESTART=5 SUFFIX=-8gib-inplace CAP_TIMEOUT=170 timeout 180 bash .dist/capacity.sh 8 3
      RESTART=5 SUFFIX=-8gib-inplace CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 2
      ;;
    Z)
      timeout 110 bash .dist/gpu-check.sh no-bench
      echo "--- capacity 3D 8 GiB, Pmax 2 (CPU: operator complexity 1.55 -> 1.37)"
      PMAX=2 RESTART=5 SUFFIX=-8gib-pmax2 CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 3
      echo "--- capacity 2D 16 GiB (the fixed context diluted)"
      RESTART=5 SUFFIX=-16gib-inplace CAP_TIMEOUT=280 timeout 290 bash .dist/capacity.sh 16 2
      ;;
    Q)
      echo "--- capacity 3D 8 GiB, Pmax 2 (CPU: operator complexity 1.55 -> 1.37)"
      PMAX=2 RESTART=5 SUFFIX=-8gib-pmax2 CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 3
      timeout 110 bash .dist/gpu-check.sh no-bench
      ;;
    Q2)
      echo "--- the memory timeline with Pmax 2, hypre's allocations traced"
      PMAX=2 TRACE=1 STEPS_LIST="in-place" timeout 100 bash .dist/memory-steps.sh 0.0005 3 0.01 \
        | tail -30
      echo "--- capacity 3D 8 GiB, Pmax 3"
      PMAX=3 RESTART=5 SUFFIX=-8gib-pmax3 CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 3
      ;;
    K)
      echo "--- the timeline, stock hypre, then the Galerkin product in 8 row blocks (traced)"
      TRACE=1 STEPS_LIST="in-place" timeout 90 bash .dist/memory-steps.sh 0.0005 3 0.01 | tail -8
      RAP_CHUNKS=8 TRACE=1 STEPS_LIST="in-place" timeout 90 bash .dist/memory-steps.sh 0.0005 3 0.01 \
        | tail -8
      echo "--- capacity 3D 8 GiB, the Galerkin product in 8 row blocks"
      RAP_CHUNKS=8 RESTART=5 SUFFIX=-8gib-rap8 CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 3
      # With cuda_hypre_row_block_galerkin_product (3D, N = 1 and 2): a longer bound.
      timeout 160 bash .dist/gpu-check.sh no-bench
      ;;
    L)
      echo "--- the small GPU solve's time a step, one knob at a time (keep_transpose's default)"
      timeout 100 bash .dist/latency.sh
      echo "--- the sweep's GPU points again (the fifth session's: 10.2 s and 24.2 s at dp 0.0025)"
      gpu_sweep 170 0.04,0.02,0.01,0.005,0.0025
      ;;
    K2)
      timeout 170 bash .dist/gpu-check.sh no-bench
      echo "--- capacity 3D 8 GiB, aggressive coarsening, the Galerkin product in 8 row blocks"
      AGGRESSIVE=1 RAP_CHUNKS=8 RESTART=5 SUFFIX=-8gib-aggressive-rap8 CAP_TIMEOUT=150 \
        timeout 160 bash .dist/capacity.sh 8 3
      echo "--- the memory-lean GPU solve, 8 iterations: stock hypre, then 8 row blocks"
      LEAN=1 timeout 80 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 7 0 fixed8
      RAP_CHUNKS=8 LEAN=1 timeout 80 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 7 0 fixed8
      ;;
    X)
      echo "--- capacity 8 GiB, restart 5, the matrix in place"
      RESTART=5 SUFFIX=-8gib-inplace CAP_TIMEOUT=170 timeout 180 bash .dist/capacity.sh 8 3
      RESTART=5 SUFFIX=-8gib-inplace CAP_TIMEOUT=150 timeout 160 bash .dist/capacity.sh 8 2
      ;;
    V)
      timeout 110 bash .dist/gpu-check.sh no-bench
      echo "--- the GPU solve with the memory-lean settings, 8 iterations"
      LEAN=1 timeout 70 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 7 0 fixed8
      ;;
    G)
      source .dist/env.sh
      echo "--- kernel bench, small (both cases run through)"
      timeout 40 eisph bench --backend cuda --storage stored --dp2d 0.001 --dp3d 0.01 \
        --repeats 3 2>&1 | tail -30
      echo "--- kernel bench, 2D 16 M and 3D 4.3 M"
      timeout 220 eisph bench --backend cuda --storage stored --dp2d 0.00025 \
        --dp3d 0.00641025641025641 --repeats 5 --json "${OUT:-/tmp}/bench-cuda.json" 2>&1 | tail -45
      echo "--- capacity 3D"
      timeout 100 bash .dist/capacity.sh 3 3
      ;;
    H)
      echo "--- 3D cavity: the last 1,200 steps again from its step-18,000 checkpoint"
      RESUME=.dist/resume/ldc3d-re1000-dp0.015625-np1-device SOLVE=device LIMIT_S=80 \
        timeout 90 bash .dist/cavity3d.sh 0.015625 1 30
      echo "--- solve speed"
      timeout 280 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 4 16 "fixed8 tol12"
      echo "--- sweep, the GPU solve (merged here with the CPU sweep of docs/figures/sweep-tgv2d)"
      gpu_sweep 170 0.04,0.02,0.01,0.005,0.0025,0.00125
      ;;
    I)
      echo "--- solve speed"
      timeout 270 bash .dist/gpu-solve.sh 0.00025 0.00641025641025641 4 16 "fixed8 tol12"
      echo "--- sweep, the GPU solve (merged here with the CPU sweep of docs/figures/sweep-tgv2d)"
      gpu_sweep 130 0.04,0.02,0.01,0.005,0.0025
      ;;
    C)
      SOLVE=device LIMIT_S=560 timeout 580 bash .dist/cavity3d.sh 0.015625 1 30
      ;;
  esac
  date -u
} 2>&1 | tee "$log"
# At most 8 files come back from $OUT: everything but the log goes in one archive.
if [ -n "${OUT:-}" ] && [ -d "$OUT" ]; then
  (cd "$OUT" && items=$(ls -A | grep -v -e '^session-' -e '^results-') && [ -n "$items" ] &&
    tar czf "results-$part.tgz" $items && rm -rf $items)
fi
