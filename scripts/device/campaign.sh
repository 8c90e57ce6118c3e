#!/usr/bin/env bash
# The GPU work in one entry point, for a GPU machine without cargo or network, from the
# repository root after scripts/device/pack.sh here and `carry: [".dist"]`:
#
#   bash scripts/device/campaign.sh PART [PART …]
#
# Parts, in the order that settles the most first:
#   setup      the CUDA hypre: installed from a packed build in .dist (hypre-cuda-sm*.tar.xz,
#              whole or in parts) where there is one, else built from .dist's hypre source
#              and packed into $OUT (xz, parts of at most 15 MB) for the next fresh node;
#              then `eisph info`
#   tests      `eisph run profiles/tgv2d.json --backend auto`, then scripts/gpu-test.sh
#              (N = 1, 2 and 4 under MPS, no skips)
#   speed      the lean 2D (16 M particles) and 3D (3.9 M) GPU solves with 8 fixed
#              iterations, to 1e-12 and to "auto" (gpu-solve.sh; CPU_RANKS=K adds CPU hypre
#              on K cores beside them)
#   smoothers  the AMG smoothers on the GPU (scripts/smoothers.sh, BACKEND=cuda)
#   table2     Table 2 and the memory checkpoints, N = 4 on one GPU under MPS
#   capacity   the largest 2D and 3D problems in 8 GiB (capacity.sh)
#   cost       cost against size: a Taylor–Green sweep from 1e5 particles up, with
#              --tolerance auto,1e-12 and the three operator sets (cost.md, sweep.md)
#   cavity     the 2D cavity at Re 1000, dp = 1/256, against Botella & Peyret
#   nodes      CPU strong scaling on the machine's cores, N = 1, 2, 4, 8, each also split
#              into 2 and 4 pretend nodes (`eisph scale --nodes`; profiles/scaling2d.json,
#              8 fixed iterations)
#
# Each part runs under `timeout` (TIMEOUT_<part> seconds, else PART_TIMEOUT, else 540:
# TIMEOUT_setup=400 TIMEOUT_tests=170 fit both in one 10-minute call) with its output in
# /tmp/campaign/PART; when it ends, however it ends, that folder is packed into
# $OUT/PART.tar.gz, so that a part cut short still returns what it did. The last lines
# printed are each part's exit status and wall time.
set -uo pipefail
cd "$(dirname "$0")/../.."
source scripts/device/env.sh
out=${OUT:-/tmp/campaign-out}
mkdir -p "$out"
summary=()
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader

part_setup() {
  local pack
  pack=$(ls .dist/hypre-cuda-sm*.tar.xz .dist/hypre-cuda-sm*.tar.xz.00 2>/dev/null | head -1)
  pack=${pack%.00}
  if [ -n "$pack" ]; then
    echo "campaign: installing the packed CUDA hypre $pack"
    time bash scripts/setup.sh --gpu --hypre-cuda "$pack"
  else
    time bash scripts/setup.sh --gpu --hypre-source .dist/hypre_2.32.0.orig.tar.gz || return
    du -h "$HOME/.local/lib/eisph/libHYPRE-cuda.so"
    bash scripts/hypre-cuda/pack.sh "$HOME/.local/lib/eisph" "$out"
  fi
  cat "$HOME/.local/lib/eisph/libHYPRE-cuda.build.txt"
}

part_tests() {
  eisph info
  eisph run profiles/tgv2d.json --backend auto --out "$1/tgv2d" --force || return
  OUT=$1 bash scripts/gpu-test.sh
}

part_speed() {
  OUT=$1 LEAN=1 bash scripts/device/gpu-solve.sh 0.00025 0.00641025641025641 5 \
    "${CPU_RANKS:-0}" "fixed8 tol12 auto"
}

part_smoothers() {
  EISPH=target/release/eisph BACKEND=cuda LOCATION=device bash scripts/smoothers.sh \
    0.001 0.01 "$1/smoothers"
}

part_table2() { OUT=$1 bash scripts/device/table2-gpu.sh; }

part_capacity() { OUT=$1 CAP_TIMEOUT=$((limit / 2 - 10)) bash scripts/device/capacity.sh 8 "2 3"; }

part_cost() {
  eisph sweep profiles/tgv2d.json --dp 0.004,0.002,0.001 --tolerance auto,1e-12 \
    --operators none,lattice,fourth_order --backend cuda --out "$1/sweep-tgv2d-gpu"
}

part_cavity() {
  python3 - "$1" <<'PY'
import json, sys
v = json.load(open("profiles/validation/ldc2d-re1000.json"))
v["name"] = "ldc2d-re1000-dp256"
v["particles"]["dp"] = 1 / 256
v["solver"]["location"] = "device"
json.dump(v, open(f"{sys.argv[1]}/ldc2d-re1000-dp256.json", "w"))
PY
  eisph run "$1/ldc2d-re1000-dp256.json" --backend auto --out "$1/ldc2d-re1000-dp256" --force
}

part_nodes() {
  nproc
  eisph scale strong profiles/scaling2d.json --partitions 1,2,4,8 --nodes 1,2,4 \
    --fixed-iterations 8 --backend cpu --out "$1/scale-nodes" && cat "$1/scale-nodes/scale.md"
}

for part in "$@"; do
  if ! declare -F "part_$part" > /dev/null; then
    echo "campaign: no part '$part' (see the script's head)" >&2
    summary+=("$part: unknown part")
    continue
  fi
  dir=/tmp/campaign/$part
  rm -rf "$dir" && mkdir -p "$dir"
  t0=$(date +%s)
  var=TIMEOUT_$part
  limit=${!var:-${PART_TIMEOUT:-540}}
  # A function cannot run under timeout(1): the part runs in a child bash that sources
  # this file's functions, so that timeout can end it and all it started.
  export -f "part_$part"
  export limit out
  timeout -k 10 "$limit" bash -c "part_$part $dir" > >(tee "$dir/$part.log") 2>&1
  rc=$?
  t1=$(date +%s)
  tar -C /tmp/campaign -czf "$out/$part.tar.gz" "$part" 2>/dev/null
  summary+=("$part: exit $rc in $((t1 - t0)) s$([ "$rc" = 124 ] && echo " (cut at ${limit} s)")")
done
printf 'campaign: %s\n' "${summary[@]}"
