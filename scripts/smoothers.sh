#!/usr/bin/env bash
# The AMG smoothers that hypre runs on a GPU (PMIS, extended+i, Pmax 4, lexicographic
# relaxation: the device's settings), each to tolerance 1e-12 and to "auto": GMRES
# iterations a step, the hierarchy's operator complexity, the main loop's time and the
# errors, on 2D Taylor-Green (tgv2d.json at DP2D) and the 3D Antuono flow (tgv3d.json at
# DP3D), beside the host's own default (Falgout, classical, symmetric hybrid Gauss-Seidel).
#   scripts/smoothers.sh [DP2D] [DP3D] [OUT]
# CASES="tgv2d tgv3d" (the default) or either alone.
# BACKEND=cuda LOCATION=device: the SPH steps and the solve on a GPU (the CUDA hypre of
# scripts/setup.sh --gpu). Writes OUT/smoothers.md (default runs/smoothers).
set -euo pipefail
cd "$(dirname "$0")/.."
E=${EISPH:-target/release/eisph}
[ -x "$E" ] || cargo build --release
dp2=${1:-0.005} dp3=${2:-0.05} out=${3:-runs/smoothers}
backend=${BACKEND:-cpu} location=${LOCATION:-host}
mkdir -p "$out"
python3 - "$E" "$dp2" "$dp3" "$out" "$backend" "$location" "${CASES:-tgv2d tgv3d}" <<'PY'
import json, re, subprocess, sys
E, dp2, dp3, out, backend, location, cases = sys.argv[1:8]
device = {"coarsening": "pmis", "interpolation": "extended_i", "max_interp_elements": 4,
          "relax_order": 0}
setups = [("host default", None)] if location == "host" else []
setups += [(s, dict(device, smoother=s)) for s in
           ["l1_jacobi", "two_stage_gauss_seidel", "two_stage_gauss_seidel_twice", "chebyshev"]]
setups.append(("l1_jacobi, 2 sweeps", dict(device, smoother="l1_jacobi", sweeps=2)))
rows = ["| case | smoother | tolerance | its/step | operator complexity | main loop (s) | "
        "solve (s) | solve s/iteration | velocity L2 | pressure L2 |",
        "|---|---|---|---|---|---|---|---|---|---|"]
for base, dp in [(c, dp2 if c == "tgv2d" else dp3) for c in cases.split()]:
    for label, amg in setups:
        for tol in ["auto", 1e-12]:
            v = json.load(open(f"profiles/{base}.json"))
            tag = re.sub(r"[^a-z0-9]+", "-", label)
            v["name"] = f"{base}-{tag}-{tol}"
            v["particles"]["dp"] = float(dp)
            a = dict(v["solver"].get("amg", {}))
            if amg:
                a.update(amg)
            a["print_statistics"] = True
            v["solver"] = {"tolerance": tol, "amg": a, "location": location}
            v["output"] = {"lines": False}
            path = f"{out}/{v['name']}.json"
            json.dump(v, open(path, "w"))
            r = subprocess.run([E, "run", path, "--out", f"{out}/{v['name']}", "--force",
                                "--quiet", "--backend", backend], capture_output=True, text=True)
            if r.returncode != 0:
                rows.append(f"| {base} | {label} | {tol} | failed: "
                            f"{r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode} | | | | | | |")
                continue
            m = json.load(open(f"{out}/{v['name']}/metrics.json"))
            oc = re.search(r"operator = ([0-9.]+)", r.stdout)
            its = m["solver_iterations"]
            mean = sum(its) / len(its)
            loop = m["main_loop_seconds"]
            timing = json.load(open(f"{out}/{v['name']}/timing.json"))
            solve = timing["columns"][0]["seconds"]["Solve PPE"]
            e = m["errors"]
            t = m["solver_tolerance"]
            rows.append(f"| {base} {m['particles']['total']} | {label} | "
                        f"{'auto (%.1e)' % t if tol == 'auto' else '%.0e' % t} | {mean:.2f} | "
                        f"{oc.group(1) if oc else '–'} | {loop:.2f} | "
                        f"{solve:.2f} | {solve / max(sum(its), 1):.2e} | "
                        f"{e['velocity_l2']:.4e} | "
                        f"{e['pressure_l2']:.4e} |")
            print(rows[-1], flush=True)
open(f"{out}/smoothers.md", "w").write("\n".join(rows) + "\n")
PY
cat "$out/smoothers.md"
