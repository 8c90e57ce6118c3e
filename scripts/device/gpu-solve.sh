#!/usr/bin/env bash
# The PPE solve in device memory (a CUDA hypre, solver.location = device) against CPU
# hypre on the machine's cores, 2D Taylor–Green and the 3D Taylor–Green, with fixed 8
# iterations, to tolerance 1e-12 or to tolerance "auto" (MODES: fixed8 tol12 auto).
# Particle-steps per second of the main loop, the solve's share, set-up time and device
# memory. Repository root, after pack.sh with a
# CUDA hypre (scripts/setup.sh --gpu).
#   scripts/device/gpu-solve.sh [DP2D] [DP3D] [STEPS] [CPU_RANKS (0: none)] [MODES]
# LEAN=1: the device runs with the memory-lean settings of capacity.sh (recomputed
# coefficients and stencil neighbour lists, restart 10, the matrix in place, the SPH state
# on the host during the set-up); names end in -lean.
# ROW_BLOCKS=K: the device runs' Galerkin product in K row blocks
# (solver.galerkin_row_blocks); names end in -rapK.
set -uo pipefail
source "$(dirname "$0")/env.sh"
dp2=${1:-0.00025} dp3=${2:-0.00641025641025641} steps=${3:-5} ranks=${4:-16}
modes=${5:-"fixed8 tol12"}
out=${OUT:-/tmp}/gpu-solve
mkdir -p "$out"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
mk() { # name base dp location mode
  python3 - "$@" "$steps" "${LEAN:-0}" "${ROW_BLOCKS:-0}" <<'PY'
import json, sys
name, base, dp, loc, mode, steps, lean, blocks = sys.argv[1:9]
v = json.load(open(base))
v["name"] = name
v["particles"]["dp"] = float(dp)
s = {"location": loc, "amg": {"coarsening": "pmis", "interpolation": "extended_i",
     "smoother": "l1_jacobi", "max_interp_elements": 4, "relax_order": 0,
     "keep_transpose": loc == "device"}}
if v["dimensions"] == 3:
    s["amg"]["strong_threshold"] = 0.5
if mode == "fixed8":
    s["fixed_iterations"] = 8
elif mode == "auto":
    s["tolerance"] = "auto"
else:
    s["tolerance"] = 1e-12
if lean == "1" and loc == "device":
    s.update(restart=10, sph_state_during_setup="host", assembly="in_place")
    v["operators"] = {"storage": "recomputed"}
if int(blocks) > 1 and loc == "device":
    s["galerkin_row_blocks"] = int(blocks)
v["solver"] = s
v["output"] = {"lines": False, "progress": "never", "keep_last_good": False}
# About `steps` steps: Δt = dp / (C u_max) with u_max ≈ u_ref = 1 (a few more where
# u_max exceeds it).
v["time"]["end_time"] = int(steps) * float(dp) / v["time"].get("dt_factor", 20.0)
json.dump(v, open(f"/tmp/{name}.json", "w"))
PY
}
run() { # name np
  local name=$1 np=$2
  /usr/bin/time -f "%e s wall, %M KiB max RSS" scripts/mps-run.sh mpirun --bind-to none \
    --oversubscribe -np "$np" eisph run "/tmp/$name.json" --backend cuda --out "/tmp/$name" \
    --force --quiet > "$out/$name.log" 2>&1
  echo "$name (N = $np): rc $? $(tail -2 "$out/$name.log" | tr '\n' ' ')"
  cp "/tmp/$name/metrics.json" "$out/$name-metrics.json" 2>/dev/null
  cp "/tmp/$name/timing.md" "$out/$name-timing.md" 2>/dev/null
  cp "/tmp/$name/memory.md" "$out/$name-memory.md" 2>/dev/null
}
lean=$([ "${LEAN:-0}" = 1 ] && echo -lean)${ROW_BLOCKS:+-rap$ROW_BLOCKS}
for mode in $modes; do
  mk "tgv2d-dev-$mode$lean" profiles/tgv2d.json "$dp2" device "$mode"
  run "tgv2d-dev-$mode$lean" 1
  mk "tgv3d-dev-$mode$lean" profiles/tgv3d.json "$dp3" device "$mode"
  run "tgv3d-dev-$mode$lean" 1
done
if [ "$ranks" -gt 0 ]; then
  mk tgv2d-cpu-fixed8 profiles/tgv2d.json "$dp2" host fixed8
  run tgv2d-cpu-fixed8 "$ranks"
  mk tgv3d-cpu-fixed8 profiles/tgv3d.json "$dp3" host fixed8
  run tgv3d-cpu-fixed8 "$ranks"
fi
python3 - "$out" <<'PY' | tee "$out/gpu-solve.md"
import json, glob, os, sys
out = sys.argv[1]
print("| run | particles | steps | its/step | s/step | particle-steps/s | solve % | set-up s |")
print("|---|---|---|---|---|---|---|---|")
for f in sorted(glob.glob(f"{out}/*-metrics.json")):
    m = json.load(open(f)); name = os.path.basename(f)[:-13]
    if "particles" not in m:
        print(f"| {name} | failed: {m.get('error')} | | | | | | |"); continue
    n, k = m["particles"]["total"], m["steps"]
    if not k: continue
    t = m["main_loop_seconds"] / k
    its = sum(m["solver_iterations"]) / k
    tm = open(f"{out}/{name}-timing.md").read() if os.path.exists(f"{out}/{name}-timing.md") else ""
    solve = ""
    for line in tm.splitlines():
        if line.startswith("| Solve PPE"):
            solve = line.split("|")[2].strip()
    print(f"| {name} | {n} | {k} | {its:.1f} | {t:.4f} | {n/t:.3e} | {solve} | {m['setup_seconds']:.1f} |")
PY
