#!/usr/bin/env bash
# Regenerate docs/validation/ on the CPU: `scripts/validation.sh CASE…` with CASE one of
# tgv tgv-fourth tgv-fine antuono antuono-fourth cavity cavity-fine hdp unpinned stability
# tolerance tolerance-bound manufactured manufactured-norms cavity-references
# stability-closure cavity-dt cavity-corners cavity-corners-steady cavity-closures plan (or all). Runs go to runs/validation/, reports and figures to docs/validation/. The cases
# run the paper's operators (operators.gradient_correction = none) and the
# lattice-consistent ones (lattice); tgv-fourth and antuono-fourth the lattice and the
# fourth-order ones (fourth_order), stability all three. Times on the 2-core dev machine: tgv 10 min,
# tgv-fourth 25 min, tgv-fine (dp 0.0025) 90 min, antuono 25 min, antuono-fourth 20 min,
# cavity 25 min, cavity-fine 20 min, hdp 1 min, unpinned 2 min, stability 5 min,
# tolerance 25 min, tolerance-bound 40 min, manufactured 10 min, manufactured-norms 35 min,
# cavity-references 100 min, stability-closure 15 min, cavity-dt 150 min, cavity-corners
# 110 min, cavity-corners-steady 70 min, cavity-closures 10 min, plan 40 min.
# The 3D cavity runs on the GPU machine: scripts/device/cavity3d.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p runs/validation
E=${EISPH:-target/release/eisph}
[ -x "$E" ] || cargo build --release
R2=1.4142135623730951 R3=1.7320508075688772
# The Re 100 cavity with its corners subtracted, steady to 1e-6 (cavity-corners and
# cavity-closures): written to $1.
re100_corners() {
  python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re100-corners"
v["case"]["corners"] = "subtracted"; v["time"]["steady_tolerance"] = 1e-6; v["time"]["end_time"] = 300.0
json.dump(v, open(sys.argv[2], "w"), indent=2)' profiles/validation/ldc2d-re100.json "$1"
}
run_case() {
  case "$1" in
  manufactured)  # no-slip walls: the three operator sets, the paper's and the incremental
    # boundary data (profiles/validation/mms2d-*.json), dp 0.04 ... 0.01
    for bd in paper incremental; do
      $E sweep profiles/validation/mms2d-$bd.json --dp 0.04,0.02,0.01 \
        --operators none,lattice,fourth_order --out runs/validation/mms2d-$bd
      mkdir -p docs/validation/mms2d
      cp runs/validation/mms2d-$bd/sweep.md docs/validation/mms2d/$bd.md
    done ;;
  manufactured-norms)  # the manufactured table's L2, L-infinity and near-wall norms, both
    # closures (run after manufactured: its sweeps are read back)
    for bd in paper incremental; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] += "-polynomial"
v["operators"]["wall_closure"] = "polynomial"; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/mms2d-$bd.json runs/validation/mms2d-$bd-polynomial.json
      $E sweep runs/validation/mms2d-$bd-polynomial.json --dp 0.04,0.02,0.01 \
        --operators lattice,fourth_order --out runs/validation/mms2d-$bd-polynomial || true
    done
    python3 -c 'import json; v = json.load(open("profiles/validation/mms2d-incremental.json"))
v["name"] = "mms2d-incremental-rk3"; v["time"]["scheme"] = "ssp_rk3"
json.dump(v, open("runs/validation/mms2d-incremental-rk3.json", "w"), indent=2)'
    $E sweep runs/validation/mms2d-incremental-rk3.json --dp 0.04,0.02,0.01 \
      --operators lattice,fourth_order --out runs/validation/mms2d-incremental-rk3
    for s in euler ssp_rk3; do
      python3 -c 'import json, sys; v = json.load(open("profiles/validation/mms2d-incremental.json"))
v["name"] = sys.argv[2]; v["operators"]["wall_closure"] = "quadratic"; v["time"]["scheme"] = sys.argv[1]
json.dump(v, open("runs/validation/" + sys.argv[2] + ".json", "w"), indent=2)' \
        $s mms2d-incremental-quadratic-$s
      $E sweep runs/validation/mms2d-incremental-quadratic-$s.json --dp 0.04,0.02,0.01 \
        --operators fourth_order,lattice --out runs/validation/mms2d-incremental-quadratic-$s
    done
    python3 scripts/run-tables.py norms \
      runs/validation/mms2d-{paper,incremental}{,-polynomial}/*/ \
      runs/validation/mms2d-incremental-rk3/*/ \
      runs/validation/mms2d-incremental-quadratic-*/*/ > docs/validation/mms2d/norms.md ;;
  manufactured-cubic)  # the cubic closure (the incremental data's pressure increment at
    # degree 2) with the fourth-order set and SSP-RK3, dp 0.04 ... 0.005, t = 0.25, with
    # the last stage's pressure and with the pressure settled
    local d=runs/validation/manufactured-cubic
    mkdir -p $d docs/validation/mms2d
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "mms2d-cubic"
v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": "cubic"}
v["time"]["scheme"] = "ssp_rk3"; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
      profiles/validation/mms2d-incremental.json $d/mms2d-cubic.json
    $E sweep $d/mms2d-cubic.json --dp 0.04,0.02,0.01,0.005 --out $d/sweep
    python3 scripts/run-tables.py norms $d/sweep/*/ > docs/validation/mms2d/cubic.md
    # the same with the pressure settled at the end time (output.settle_pressure = 10)
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "mms2d-cubic-settled"
v["output"]["settle_pressure"] = 10; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
      $d/mms2d-cubic.json $d/mms2d-cubic-settled.json
    $E sweep $d/mms2d-cubic-settled.json --dp 0.04,0.02,0.01,0.005 --out $d/settled
    python3 scripts/run-tables.py norms $d/settled/*/ > docs/validation/mms2d/cubic-settled.md ;;
  cavity-cubic)  # the Re 1000 cavity with the mirror, quadratic and cubic closures
    # (fourth-order set, incremental data), dp 1/32 and 1/64, with the uniform lid (its
    # sweep's chart: error against wall time per closure) and the quadratic and cubic ones
    # with a regularised lid
    local d=runs/validation/cavity-cubic
    mkdir -p $d docs/validation/cavity-references
    for lid in uniform regularised; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re1000-" + sys.argv[3]
v["case"]["lid"] = sys.argv[3]; v["operators"] = {"gradient_correction": "fourth_order"}
v["time"]["boundary_data"] = "incremental"; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/ldc2d-re1000.json $d/ldc2d-re1000-$lid.json $lid
      closures=quadratic,cubic; [ $lid = uniform ] && closures=mirror,quadratic,cubic
      $E sweep $d/ldc2d-re1000-$lid.json --dp 0.03125,0.015625 --wall-closures $closures \
        --out $d/$lid
    done
    python3 scripts/run-tables.py cavity $d/uniform/*/ $d/regularised/*/ \
      > docs/validation/cavity-references/re1000-cubic.md
    cp $d/uniform/sweep.md docs/validation/cavity-references/re1000-closures.md
    cp $d/uniform/sweep.svg docs/validation/cavity-references/re1000-closures.svg ;;
  cavity-references)  # the 2D cavity against Botella & Peyret (Re 1000, dp 1/64: every
    # closure, operator set and boundary data) and Marchi et al. (Re 100, dp 1/32 ... 1/128)
    mkdir -p docs/validation/cavity-references
    for v in none-mirror-paper none-mirror-incremental lattice-mirror-paper \
        fourth_order-mirror-paper fourth_order-mirror-incremental none-polynomial-paper \
        fourth_order-polynomial-paper fourth_order-polynomial-incremental \
        fourth_order-quadratic-paper fourth_order-quadratic-incremental; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); o, c, b = sys.argv[3].split("-")
v["name"] = "ldc2d-re1000-" + sys.argv[3]; v["operators"] = {"gradient_correction": o, "wall_closure": c}
v["time"]["boundary_data"] = b; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/ldc2d-re1000.json runs/validation/ldc2d-re1000-$v.json $v
      $E run runs/validation/ldc2d-re1000-$v.json --out runs/validation/cavity-references/re1000/$v \
        --force --quiet || true
    done
    python3 scripts/run-tables.py cavity runs/validation/cavity-references/re1000/*/ \
      > docs/validation/cavity-references/re1000.md
    for c in mirror quadratic; do for n in 32 128; do
      v=fourth_order-$c-paper-dp$n
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re1000-" + sys.argv[3]
v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": sys.argv[4]}
v["particles"]["dp"] = 1 / int(sys.argv[5]); json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/ldc2d-re1000.json runs/validation/ldc2d-re1000-$v.json $v $c $n
      $E run runs/validation/ldc2d-re1000-$v.json --out runs/validation/cavity-references/re1000-fine/$v \
        --force --quiet
    done; done
    python3 scripts/run-tables.py cavity runs/validation/cavity-references/re1000-fine/*/ \
      runs/validation/cavity-references/re1000/fourth_order-{mirror,quadratic}-paper/ \
      > docs/validation/cavity-references/re1000-fine.md
    # The error estimates (Richardson, GCI) of both families against Botella & Peyret
    $E report runs/validation/cavity-references/re1000-fine/*/ \
      runs/validation/cavity-references/re1000/fourth_order-{mirror,quadratic}-paper/ \
      --out runs/validation/cavity-references/re1000-estimates
    sed -n '/^## Error estimates/,/^## Line profiles/p' \
      runs/validation/cavity-references/re1000-estimates/report.md | sed '$d' \
      > docs/validation/cavity-references/re1000-estimates.md
    cp runs/validation/cavity-references/re1000-estimates/{estimates,gci}-*.csv \
      docs/validation/cavity-references/
    $E sweep profiles/validation/ldc2d-re100.json --dp 0.03125,0.015625,0.0078125 \
      --operators none,lattice,fourth_order --out runs/validation/cavity-references/re100-paper
    $E sweep profiles/validation/ldc2d-re100-incremental.json --dp 0.03125,0.015625,0.0078125 \
      --operators lattice,fourth_order --out runs/validation/cavity-references/re100-incremental
    python3 -c 'import json; v = json.load(open("profiles/validation/ldc2d-re100.json"))
v["name"] = "ldc2d-re100-quadratic"; v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": "quadratic"}
json.dump(v, open("runs/validation/ldc2d-re100-quadratic.json", "w"), indent=2)'
    $E sweep runs/validation/ldc2d-re100-quadratic.json --dp 0.03125,0.015625,0.0078125 \
      --out runs/validation/cavity-references/re100-quadratic
    python3 -c 'import json; v = json.load(open("runs/validation/ldc2d-re100-quadratic.json"))
v["name"] += "-incremental"; v["time"]["boundary_data"] = "incremental"
json.dump(v, open("runs/validation/ldc2d-re100-quadratic-incremental.json", "w"), indent=2)'
    $E sweep runs/validation/ldc2d-re100-quadratic-incremental.json --dp 0.03125,0.015625 \
      --out runs/validation/cavity-references/re100-quadratic-incremental
    python3 scripts/run-tables.py cavity runs/validation/cavity-references/re100-*/*/ \
      > docs/validation/cavity-references/re100.md
    for bd in paper incremental; do
      for f in md svg png; do
        cp runs/validation/cavity-references/re100-$bd/sweep.$f \
          docs/validation/cavity-references/re100-$bd-sweep.$f
      done
    done ;;
  stability-closure)  # the stability maps of the polynomial wall closures beside the mirror's:
    # the cavity (dp 1/32, as in stability) and the manufactured flow (dp 0.04)
    python3 -c 'import json
for c in ["polynomial", "quadratic", "cubic"]:
    v = json.load(open("profiles/ldc2d.json")); v["name"] = "ldc2d-" + c
    v["particles"]["dp"] = 0.03125; v["time"]["viscous_dt_factor"] = 10.0; v["time"].pop("steady_tolerance")
    v["operators"] = {"wall_closure": c}
    json.dump(v, open(f"runs/validation/stab-ldc2d-{c}.json", "w"), indent=2)
for c in ["mirror", "polynomial", "quadratic", "cubic"]:
    v = json.load(open("profiles/validation/mms2d-incremental.json")); v["name"] = "mms2d-" + c
    v["particles"]["dp"] = 0.04; v["operators"]["wall_closure"] = c
    json.dump(v, open(f"runs/validation/stab-mms2d-{c}.json", "w"), indent=2)'
    for c in polynomial quadratic cubic; do
      $E stability runs/validation/stab-ldc2d-$c.json --dt-factors 20,10,5,2,1 \
        --reynolds 10,100,1000,10000 --flow-times 5 --operators none,lattice,fourth_order \
        --out runs/validation/stability-ldc2d-$c
    done
    for c in mirror polynomial quadratic cubic; do
      $E stability runs/validation/stab-mms2d-$c.json --dt-factors 40,20,10,5,2 \
        --reynolds 10,100,1000 --flow-times 1 --operators lattice,fourth_order \
        --out runs/validation/stability-mms2d-$c
    done
    for m in ldc2d-polynomial ldc2d-quadratic ldc2d-cubic mms2d-mirror mms2d-polynomial \
        mms2d-quadratic mms2d-cubic; do
      cp runs/validation/stability-$m/stability.svg docs/validation/stability-$m.svg
      cp runs/validation/stability-$m/stability.md docs/validation/stability-$m.md
    done ;;
  tgv)  # Fig. 7 and 8: 2D Taylor-Green, Re 1000, t = 1, dp 0.04 ... 0.005
    $E sweep profiles/validation/tgv2d-t1.json --dp 0.04,0.02,0.01,0.005 \
      --operators none,lattice --out runs/validation/tgv2d-t1
    $E report runs/validation/tgv2d-t1/*/ --out docs/validation/tgv2d-t1 ;;
  tgv-fourth)  # the fourth-order operators: exact-state dummies, consistent boundary data
    $E sweep profiles/validation/tgv2d-t1-exact.json --dp 0.04,0.02,0.01,0.005 \
      --operators lattice,fourth_order --out runs/validation/tgv2d-t1-exact
    python3 -c 'import json; v = json.load(open("profiles/validation/tgv2d-t1-exact.json"))
v["name"] = "tgv2d-t1-exact-euler"; v["time"]["scheme"] = "euler"
json.dump(v, open("runs/validation/tgv2d-t1-exact-euler.json", "w"), indent=2)'
    $E sweep runs/validation/tgv2d-t1-exact-euler.json --dp 0.04,0.02,0.01,0.005 \
      --operators fourth_order --out runs/validation/tgv2d-t1-exact-euler
    $E report runs/validation/tgv2d-t1-exact/*/ --out docs/validation/tgv2d-t1-exact
    cp runs/validation/tgv2d-t1-exact-euler/sweep.md docs/validation/tgv2d-t1-exact/euler.md
    mkdir -p docs/figures/sweep-tgv2d-fourth-order
    cp runs/validation/tgv2d-t1-exact/sweep.{md,csv,svg,png} docs/figures/sweep-tgv2d-fourth-order/
    # What limits the order: the wall data and the time step, fourth order at dp = 0.02.
    python3 - "$E" <<'PY'
import json, subprocess, sys
base = json.load(open("profiles/validation/tgv2d-t1-exact.json"))
rows = ["| dummies | boundary data | scheme | C | velocity L2 | pressure L2 |", "|---|---|---|---|---|---|"]
for dummies, data, scheme, c in [("extrapolated", "paper", "euler", 20), ("exact_state", "paper", "euler", 20),
        ("exact_state", "paper", "euler", 80), ("exact_state", "consistent", "euler", 20),
        ("exact_state", "consistent", "euler", 80), ("exact_state", "consistent", "ssp_rk2", 20),
        ("exact_state", "consistent", "ssp_rk3", 20)]:
    v = json.loads(json.dumps(base))
    v["name"] = f"tgv2d-t1-limits-{dummies}-{data}-{scheme}-{c}"
    v["case"]["dummy_velocity"] = dummies
    v["time"].update(boundary_data=data, scheme=scheme, dt_factor=c)
    v["output"] = {"lines": False}
    path = f"runs/validation/{v['name']}.json"
    json.dump(v, open(path, "w"))
    out = f"runs/validation/limits/{v['name']}"
    subprocess.run([sys.argv[1], "run", path, "--out", out, "--force", "--quiet"], check=True)
    e = json.load(open(out + "/metrics.json"))["errors"]
    rows.append(f"| {dummies} | {data} | {scheme} | {c} | {e['velocity_l2']:.3e} | {e['pressure_l2']:.3e} |")
open("docs/validation/tgv2d-t1-exact/limits.md", "w").write("\n".join(rows) + "\n")
print("\n".join(rows))
PY
    ;;
  antuono-fourth)  # the 3D Antuono flow with both consistent sets, exact-state dummies
    $E sweep profiles/validation/antuono-t1-exact.json --dp 0.05,0.04,0.03125 \
      --operators lattice,fourth_order --out runs/validation/antuono-t1-exact
    $E report runs/validation/antuono-t1-exact/*/ --out docs/validation/antuono-t1-exact ;;
  tgv-fine)  # the same at dp = 0.0025 (165,649 particles, 8,000 steps a run)
    $E sweep profiles/validation/tgv2d-t1.json --dp 0.0025 --operators none,lattice \
      --out runs/validation/tgv2d-t1-fine
    $E report runs/validation/tgv2d-t1-fine/*/ --out docs/validation/tgv2d-t1-fine ;;
  antuono)  # Fig. 10: 3D Antuono, Re 50, t = 1, h/dp = sqrt 2 against sqrt 3
    $E sweep profiles/validation/antuono-t1.json --dp 0.05,0.04,0.03125,0.025 \
      --h-over-dp $R2,$R3 --operators none,lattice --out runs/validation/antuono-t1
    $E report runs/validation/antuono-t1/*/ --out docs/validation/antuono-t1 ;;
  cavity)  # 2D cavity, Re 100 and 1000, dp 1/64, against Ghia et al. (1982)
    for re in 100 1000; do
      $E run profiles/validation/ldc2d-re$re.json --out runs/validation/ldc2d/re$re --force --quiet
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] += "-lattice"
v["operators"] = {"gradient_correction": "lattice"}; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/ldc2d-re$re.json runs/validation/ldc2d-re$re-lattice.json
      $E run runs/validation/ldc2d-re$re-lattice.json --out runs/validation/ldc2d/re$re-lattice \
        --force --quiet
    done
    $E report runs/validation/ldc2d/re{100,1000}{,-lattice} --out docs/validation/ldc2d ;;
  cavity-fine)  # the same at dp = 1/128, the lattice-consistent operators
    for re in 100 1000; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] += "-dp128"
v["particles"]["dp"] = 0.0078125; v["operators"] = {"gradient_correction": "lattice"}
json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/ldc2d-re$re.json runs/validation/ldc2d-re$re-dp128.json
      $E run runs/validation/ldc2d-re$re-dp128.json --out runs/validation/ldc2d-fine/re$re \
        --force --quiet
    done
    $E report runs/validation/ldc2d-fine/re{100,1000} --out docs/validation/ldc2d-fine ;;
  tolerance)  # solver.tolerance = "auto" against 1e-12: errors and iterations a step
    mkdir -p docs/validation/tolerance
    $E sweep profiles/tgv2d.json --dp 0.04,0.02,0.01,0.005,0.0025 --tolerance auto,1e-12 \
      --out runs/validation/tolerance/tgv2d
    $E sweep profiles/validation/tgv2d-t1-exact.json --dp 0.04,0.02,0.01 \
      --tolerance auto,1e-12 --out runs/validation/tolerance/tgv2d-fourth
    $E sweep profiles/validation/antuono-t1-exact.json --dp 0.05,0.04 \
      --tolerance auto,1e-12 --out runs/validation/tolerance/antuono-fourth
    $E sweep profiles/ldc2d.json --dp 0.03125,0.015625 --tolerance auto,1e-12 \
      --out runs/validation/tolerance/ldc2d
    for s in tgv2d tgv2d-fourth antuono-fourth ldc2d; do
      cp runs/validation/tolerance/$s/sweep.md docs/validation/tolerance/$s.md
    done
    mkdir -p docs/figures/cost-tgv2d-cpu
    cp runs/validation/tolerance/tgv2d/cost.{md,svg,png} docs/figures/cost-tgv2d-cpu/ ;;
  tolerance-bound)  # the loosest tolerance within 1 % of the 1e-12 errors, per dp and set
    mkdir -p docs/validation/tolerance
    $E sweep profiles/tgv2d.json --dp 0.04,0.02,0.01 \
      --tolerance 1e-2,1e-3,1e-4,1e-5,1e-6,1e-8,1e-12 --out runs/validation/tolerance/bound
    $E sweep profiles/tgv2d.json --dp 0.005,0.0025 --tolerance 1e-4,1e-5,1e-6,1e-7,1e-12 \
      --out runs/validation/tolerance/bound-fine
    $E redraw runs/validation/tolerance/bound --merge runs/validation/tolerance/bound-fine
    cp runs/validation/tolerance/bound/sweep.md docs/validation/tolerance/bound-lattice.md
    $E sweep profiles/validation/tgv2d-t1-exact.json --dp 0.04,0.02,0.01 \
      --tolerance 1e-6,1e-7,1e-8,1e-9,1e-10,1e-12 --out runs/validation/tolerance/bound-fourth
    cp runs/validation/tolerance/bound-fourth/sweep.md docs/validation/tolerance/bound-fourth.md ;;
  hdp)  # below h/dp = sqrt 2: errors of 2D Taylor-Green (t = 0.2) from h/dp 1 to sqrt 2
    $E sweep profiles/tgv2d.json --dp 0.02,0.01 --h-over-dp 1.0,1.1,1.2,1.3,$R2 \
      --out runs/validation/hdp
    mkdir -p docs/validation/hdp
    cp runs/validation/hdp/sweep.{md,csv,svg,png} docs/validation/hdp/ ;;
  unpinned)  # the all-Neumann cavity PPE left unpinned on N = 1, 2, 4 (the paper's 4.2)
    for tol in 1e-8 1e-4; do
      for n in 1 2 4; do
        for pin in pinned unpinned; do
          flag=$([ $pin = unpinned ] && echo --unpinned || true)
          sed "s/\"tolerance\": 1e-08/\"tolerance\": $tol/" profiles/validation/ldc2d-map.json \
            > runs/validation/ldc2d-map-$tol.json
          $E stability runs/validation/ldc2d-map-$tol.json --dt-factors 10 --reynolds 100,1000 \
            --partitions $n $flag --out runs/validation/unpinned/tol$tol-n$n-$pin > /dev/null
        done
      done
    done
    mkdir -p docs/validation/unpinned
    python3 - <<'PY'
import json, glob
rows = ["| tolerance | N | pressure | Re | outcome | GMRES its / step | message |", "|---|---|---|---|---|---|---|"]
for f in sorted(glob.glob("runs/validation/unpinned/*/stability.json")):
    m = json.load(open(f))
    tol = f.split("/")[-2][3:].rsplit("-n", 1)[0]
    for c in m["cells"]:
        its = c["mean_iterations"]
        rows.append(f"| {tol} | {m['partitions']} | {'pinned' if m['pinned'] else 'unpinned'} | "
                    f"{c['reynolds']:g} | {c['outcome']} | {'' if its is None else f'{its:.2f}'} | "
                    f"{(c['message'] or '').split(';')[0]} |")
open("docs/validation/unpinned/unpinned.md", "w").write("\n".join(rows) + "\n")
print("\n".join(rows))
PY
    ;;
  stability)  # where each operator set fails: 2D Taylor-Green (dp 0.04) and cavity (1/32)
    python3 -c 'import json; v = json.load(open("profiles/tgv2d.json")); v["name"] = "tgv2d"
v["particles"]["dp"] = 0.04; v["time"]["viscous_dt_factor"] = 10.0
json.dump(v, open("runs/validation/stab-tgv2d.json", "w"), indent=2)
v = json.load(open("profiles/ldc2d.json")); v["name"] = "ldc2d"; v["particles"]["dp"] = 0.03125
v["time"]["viscous_dt_factor"] = 10.0; v["time"].pop("steady_tolerance")
json.dump(v, open("runs/validation/stab-ldc2d.json", "w"), indent=2)'
    $E stability runs/validation/stab-tgv2d.json --dt-factors 20,5,2,1,0.5 \
      --reynolds 10,1000,100000 --flow-times 3 --operators none,lattice,fourth_order \
      --out runs/validation/stability-tgv2d
    $E stability runs/validation/stab-ldc2d.json --dt-factors 20,10,5,2,1 \
      --reynolds 10,100,1000,10000 --flow-times 5 --operators none,lattice,fourth_order \
      --out runs/validation/stability-ldc2d
    for m in tgv2d ldc2d; do
      cp runs/validation/stability-$m/stability.svg docs/validation/stability-$m.svg
      cp runs/validation/stability-$m/stability.md docs/validation/stability-$m.md
    done ;;
  manufactured-times)  # the quadratic closure (fourth-order set, SSP-RK3, incremental data)
    # at t = 1 and 2, where the amplitude changes fastest (da/dt = π), beside t = 0.25
    # (da/dt = 0), dp 0.04 and 0.02
    local d=runs/validation/manufactured-times
    mkdir -p $d docs/validation/mms2d
    for T in 0.25 1 2; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "mms2d-t" + sys.argv[3]
v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": "quadratic"}
v["time"]["scheme"] = "ssp_rk3"; v["time"]["end_time"] = float(sys.argv[3]); json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        profiles/validation/mms2d-incremental.json $d/mms2d-t$T.json $T
      $E sweep $d/mms2d-t$T.json --dp 0.04,0.02 --out $d/t$T
    done
    for T in 0.25 1 2; do echo "t = $T:"; echo; python3 scripts/run-tables.py norms $d/t$T/*/; echo
    done > docs/validation/mms2d/times.md ;;
  manufactured-dt)  # the same setting at t = 1 with the time step halved twice at fixed
    # spacing (dt_factor 20, 40, 80; dp 0.04 and 0.02): which of the errors is the time step's
    local d=runs/validation/manufactured-dt
    mkdir -p $d docs/validation/mms2d
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "mms2d-dt"
v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": "quadratic"}
v["time"]["scheme"] = "ssp_rk3"; v["time"]["end_time"] = 1.0; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
      profiles/validation/mms2d-incremental.json $d/mms2d-dt.json
    $E sweep $d/mms2d-dt.json --dp 0.04,0.02 --dt-factors 20,40,80 --out $d/sweep
    python3 scripts/run-tables.py norms $d/sweep/*/ > docs/validation/mms2d/dt.md ;;
  manufactured-settled)  # the same setting at t = 1 with the pressure settled at the end
    # time (output.settle_pressure = 10), dp 0.04 and 0.02
    local d=runs/validation/manufactured-settled
    mkdir -p $d docs/validation/mms2d
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "mms2d-settled"
v["operators"] = {"gradient_correction": "fourth_order", "wall_closure": "quadratic"}
v["time"]["scheme"] = "ssp_rk3"; v["time"]["end_time"] = 1.0; v["output"]["settle_pressure"] = 10
json.dump(v, open(sys.argv[2], "w"), indent=2)' profiles/validation/mms2d-incremental.json $d/mms2d-settled.json
    $E sweep $d/mms2d-settled.json --dp 0.04,0.02 --out $d/sweep
    python3 scripts/run-tables.py norms $d/sweep/*/ > docs/validation/mms2d/settled.md ;;
  cavity-converged)  # the Re 100 cavity at the 1e-4 level: the fourth-order set with mirror
    # walls steady to 1e-6 (the profile's 1e-4 leaves a time error of that size), dp 1/32 ...
    # 1/128, and the mirror and quadratic closures with a regularised lid (no singular corner)
    local d=runs/validation/cavity-converged
    mkdir -p $d docs/validation/cavity-references
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re100-steady"
v["operators"] = {"gradient_correction": "fourth_order"}
v["time"]["steady_tolerance"] = 1e-6; v["time"]["end_time"] = 300.0; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
      profiles/validation/ldc2d-re100.json $d/ldc2d-re100-steady.json
    $E sweep $d/ldc2d-re100-steady.json --dp 0.03125,0.015625,0.0078125 --out $d/steady
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re100-regularised"
v["case"]["lid"] = "regularised"; v["operators"] = {"gradient_correction": "fourth_order"}
json.dump(v, open(sys.argv[2], "w"), indent=2)' profiles/validation/ldc2d-re100.json $d/ldc2d-re100-regularised.json
    $E sweep $d/ldc2d-re100-regularised.json --dp 0.03125,0.015625 --wall-closures mirror,quadratic \
      --out $d/regularised
    python3 scripts/run-tables.py cavity $d/steady/*/ > docs/validation/cavity-references/re100-steady.md
    $E report $d/steady/*/ --out docs/validation/cavity-references/re100-steady > /dev/null
    python3 scripts/run-tables.py cavity $d/regularised/*/ > docs/validation/cavity-references/re100-regularised.md ;;
  cavity-dt)  # the cavity's steady state against the time step: C = 10 and 40 (dt = dp /
    # (C u_max)); Re 100 steady to 1e-6 with the lattice and the fourth-order sets, dp 1/32
    # and 1/64, and at 1/32 with the regularised lid (no singular corner), with the
    # quadratic closure too
    local d=runs/validation/cavity-dt
    mkdir -p $d docs/validation/cavity-references
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re100-dt"
v["time"]["steady_tolerance"] = 1e-6; v["time"]["end_time"] = 300.0; json.dump(v, open(sys.argv[2], "w"), indent=2)
v["name"] = "ldc2d-re100-dt-regularised"; v["case"]["lid"] = "regularised"; json.dump(v, open(sys.argv[3], "w"), indent=2)' \
      profiles/validation/ldc2d-re100.json $d/ldc2d-re100-dt.json $d/ldc2d-re100-dt-regularised.json
    $E sweep $d/ldc2d-re100-dt.json --dp 0.03125,0.015625 --operators lattice,fourth_order \
      --dt-factors 10,40 --out $d/uniform
    $E sweep $d/ldc2d-re100-dt-regularised.json --dp 0.03125 --operators lattice,fourth_order \
      --dt-factors 10,40 --out $d/regularised
    $E sweep $d/ldc2d-re100-dt-regularised.json --dp 0.03125 --operators fourth_order \
      --wall-closures quadratic --dt-factors 10,40 --out $d/regularised-quadratic
    # The fourth-order set with the quadratic closure: Re 100 at 1/32 and 1/64 with C = 10,
    # at 1/32 with C = 40; Re 1000 at 1/64 beside the mirror, and at 1/96 with C = 40
    $E sweep $d/ldc2d-re100-dt.json --dp 0.03125,0.015625 --operators fourth_order \
      --wall-closures quadratic --dt-factors 10 --out $d/quadratic
    $E sweep $d/ldc2d-re100-dt.json --dp 0.03125 --operators fourth_order \
      --wall-closures quadratic --dt-factors 40 --out $d/quadratic-c40
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re1000-dt"
v["particles"]["dp"] = 0.015625; v["operators"] = {"gradient_correction": "fourth_order"}
json.dump(v, open(sys.argv[2], "w"), indent=2)' profiles/validation/ldc2d-re1000.json $d/ldc2d-re1000-dt.json
    $E sweep $d/ldc2d-re1000-dt.json --wall-closures mirror,quadratic --dt-factors 10,40 --out $d/re1000
    $E sweep $d/ldc2d-re1000-dt.json --dp 0.010416666666666666 --wall-closures quadratic \
      --dt-factors 40 --out $d/re1000-fine
    python3 scripts/run-tables.py cavity $d/quadratic/*/ $d/quadratic-c40/*/ > docs/validation/cavity-references/re100-dt-quadratic.md
    python3 scripts/run-tables.py cavity $d/re1000/*/ $d/re1000-fine/*/ > docs/validation/cavity-references/re1000-dt.md
    python3 scripts/run-tables.py cavity $d/uniform/*/ > docs/validation/cavity-references/re100-dt.md
    python3 scripts/run-tables.py cavity $d/regularised/*/ $d/regularised-quadratic/*/ > docs/validation/cavity-references/re100-dt-regularised.md ;;
  cavity-corners)  # the uniform lid's corner singularity subtracted (case.corners =
    # "subtracted"): Re 100 steady to 1e-6, the lattice and fourth-order sets with the
    # mirror (dp 1/32, 1/64) and the fourth-order set with the quadratic closure (1/32 ...
    # 1/128), C = 10; the same at 1/32 and 1/64 with C = 20 and 40; Re 1000 against
    # Botella & Peyret, the fourth-order set with the quadratic closure at 1/64, 1/96, 1/128;
    # then with the incremental boundary data
    local d=runs/validation/cavity-corners
    mkdir -p $d docs/validation/cavity-references
    re100_corners $d/ldc2d-re100-corners.json
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re1000-corners"
v["case"]["corners"] = "subtracted"; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
      profiles/validation/ldc2d-re1000.json $d/ldc2d-re1000-corners.json
    $E sweep $d/ldc2d-re100-corners.json --dp 0.03125,0.015625 --operators lattice,fourth_order \
      --dt-factors 10 --out $d/re100-mirror
    $E sweep $d/ldc2d-re100-corners.json --dp 0.03125,0.015625,0.0078125 --operators fourth_order \
      --wall-closures quadratic --dt-factors 10 --out $d/re100-quadratic
    $E sweep $d/ldc2d-re100-corners.json --dp 0.03125 --operators lattice --dt-factors 40 \
      --out $d/re100-mirror-c40
    $E sweep $d/ldc2d-re100-corners.json --dp 0.03125 --operators fourth_order \
      --wall-closures quadratic --dt-factors 20,40 --out $d/re100-quadratic-c
    $E sweep $d/ldc2d-re100-corners.json --dp 0.015625 --operators fourth_order \
      --wall-closures quadratic --dt-factors 40 --out $d/re100-quadratic-c40
    $E sweep $d/ldc2d-re1000-corners.json --dp 0.015625,0.010416666666666666,0.0078125 \
      --operators fourth_order --wall-closures quadratic --dt-factors 10 --out $d/re1000
    # The incremental boundary data with the corners subtracted: C = 10 and 40 at 1/32,
    # then C = 10 at 1/64 and 1/128 (Re 100), C = 10 at 1/64 (Re 1000)
    for re in 100 1000; do
      python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] += "-incremental"
v["time"]["boundary_data"] = "incremental"; json.dump(v, open(sys.argv[2], "w"), indent=2)' \
        $d/ldc2d-re$re-corners.json $d/ldc2d-re$re-corners-incremental.json
    done
    $E sweep $d/ldc2d-re100-corners-incremental.json --dp 0.03125 --operators fourth_order \
      --wall-closures quadratic,mirror --dt-factors 10,40 --out $d/re100-incremental
    $E sweep $d/ldc2d-re100-corners-incremental.json --dp 0.015625,0.0078125 \
      --operators fourth_order --wall-closures quadratic --dt-factors 10 --out $d/re100-incremental-fine
    $E sweep $d/ldc2d-re1000-corners-incremental.json --dp 0.015625 --operators fourth_order \
      --wall-closures quadratic --dt-factors 10 --out $d/re1000-incremental
    python3 scripts/run-tables.py cavity $d/re100-mirror/*/ $d/re100-quadratic/*/ \
      > docs/validation/cavity-references/re100-corners.md
    python3 scripts/run-tables.py cavity $d/re100-mirror/*0.03125*/ $d/re100-mirror-c40/*/ \
      $d/re100-quadratic/*0.03125*/ $d/re100-quadratic/*0.015625*/ $d/re100-quadratic-c/*/ \
      $d/re100-quadratic-c40/*/ > docs/validation/cavity-references/re100-corners-dt.md
    # The stability map of the cavity with the corners subtracted, the mirror and the
    # quadratic closure (as `stability` and `stability-closure` map them discretised)
    for c in mirror quadratic; do
      python3 -c 'import json, sys; v = json.load(open("profiles/ldc2d.json")); v["name"] = "ldc2d-corners-" + sys.argv[1]
v["particles"]["dp"] = 0.03125; v["time"]["viscous_dt_factor"] = 10.0; v["time"].pop("steady_tolerance")
v["case"]["corners"] = "subtracted"; v["operators"] = {"wall_closure": sys.argv[1]}
json.dump(v, open(sys.argv[2], "w"), indent=2)' $c $d/stab-ldc2d-corners-$c.json
      $E stability $d/stab-ldc2d-corners-$c.json --dt-factors 20,10,5,2,1 \
        --reynolds 10,100,1000,10000 --flow-times 5 --operators none,lattice,fourth_order \
        --out $d/stability-$c
      cp $d/stability-$c/stability.svg docs/validation/stability-ldc2d-corners-$c.svg
      cp $d/stability-$c/stability.md docs/validation/stability-ldc2d-corners-$c.md
    done
    python3 scripts/run-tables.py cavity $d/re100-incremental/*/ $d/re100-incremental-fine/*/ \
      > docs/validation/cavity-references/re100-corners-incremental.md
    python3 scripts/run-tables.py cavity $d/re1000/*/ $d/re1000-incremental/*/ \
      > docs/validation/cavity-references/re1000-corners.md ;;
  cavity-corners-steady)  # Re 1000 against Botella & Peyret to the steady state: the
    # corners subtracted, the incremental boundary data, the fourth-order set with the
    # quadratic closure, C = 5 (the steady state does not depend on it), steady to 1e-6
    # (by t = 140 at dp = 1/64), at 1/64, 1/96 and 1/128
    local d=runs/validation/cavity-corners
    mkdir -p $d docs/validation/cavity-references
    python3 -c 'import json, sys; v = json.load(open(sys.argv[1])); v["name"] = "ldc2d-re1000-corners-steady"
v["case"]["corners"] = "subtracted"; v["time"]["boundary_data"] = "incremental"
v["time"]["steady_tolerance"] = 1e-6; v["time"]["end_time"] = 300.0
json.dump(v, open(sys.argv[2], "w"), indent=2)' profiles/validation/ldc2d-re1000.json $d/ldc2d-re1000-corners-steady.json
    $E sweep $d/ldc2d-re1000-corners-steady.json --dp 0.015625,0.010416666666666666,0.0078125 \
      --operators fourth_order --wall-closures quadratic --dt-factors 5 --out $d/re1000-steady
    python3 scripts/run-tables.py cavity $d/re1000-steady/*/ \
      > docs/validation/cavity-references/re1000-corners-steady.md ;;
  cavity-closures)  # the speed-accuracy chart of the cavity per wall closure: Re 100
    # against Marchi, the corners subtracted, steady to 1e-6, the lattice and fourth-order
    # sets with the mirror and the quadratic closure at dp 1/32 and 1/64, C = 10
    local d=runs/validation/cavity-corners
    mkdir -p $d docs/validation/cavity-references/closures
    re100_corners $d/ldc2d-re100-corners.json
    $E sweep $d/ldc2d-re100-corners.json --dp 0.03125,0.015625 --operators lattice,fourth_order \
      --wall-closures mirror,quadratic --dt-factors 10 --out $d/re100-closures
    cp $d/re100-closures/{sweep.md,sweep.svg,sweep.png} docs/validation/cavity-references/closures/ ;;
  plan)  # eisph plan against the truth: the Taylor-Green flow (exact-state walls) at three
    # targets and the Re 100 cavity (Marchi et al.) at two, each chosen setting run (--run:
    # on a miss, re-planned and run again), and a reference sweep over the same settings for
    # the cheapest point that meets each target
    local d=runs/validation/plan T=profiles/validation/tgv2d-plan.json C=profiles/validation/ldc2d-re100.json
    $E sweep $T --dp 0.05,0.04,0.03125,0.025,0.02,0.016666666666666666,0.0125,0.01 \
      --operators none,lattice,fourth_order --schemes euler,ssp_rk3 --dt-factors 20,5 --out $d/tgv2d-sweep
    for t in 1e-3 1e-4 1e-5; do
      $E plan $T --target error=$t --operators none,lattice,fourth_order --schemes euler,ssp_rk3 \
        --dt-factors 20,5 --run --out $d/tgv2d-$t
    done
    $E sweep $C --dp 0.041666666666666664,0.03125,0.020833333333333332,0.015625,0.010416666666666666 \
      --operators lattice,fourth_order --out $d/ldc2d-re100-sweep
    for t in 3e-3 1e-3; do
      $E plan $C --target error=$t --operators lattice,fourth_order --run --out $d/ldc2d-re100-$t
    done
    # Re 1000 against Botella & Peyret: the lattice set blows up at the coarse spacings, so
    # the reference sweep is the fourth-order set's alone
    local R=profiles/validation/ldc2d-re1000.json
    $E sweep $R --dp 0.015625,0.0125,0.010416666666666666 --operators fourth_order \
      --out $d/ldc2d-re1000-sweep
    for t in 5e-2 2.5e-2; do
      $E plan $R --target error=$t --operators lattice,fourth_order --run --out $d/ldc2d-re1000-$t
    done
    { echo "Taylor-Green flow, Re 1000, t = 0.2, exact-state walls (\`$T\`):"; echo
      python3 scripts/plan-table.py $d/tgv2d-sweep $d/tgv2d-1e-*/; echo
      echo "Cavity, Re 100, against Marchi et al. (2009) (\`$C\`):"; echo
      python3 scripts/plan-table.py $d/ldc2d-re100-sweep $d/ldc2d-re100-*e-3/; echo
      echo "Cavity, Re 1000, against Botella & Peyret (1998) (\`$R\`):"; echo
      python3 scripts/plan-table.py $d/ldc2d-re1000-sweep $d/ldc2d-re1000-*e-2/; } \
      > docs/validation/plan-table.md ;;
  *) echo "validation: unknown case $1 (tgv tgv-fourth tgv-fine antuono antuono-fourth cavity cavity-fine hdp unpinned stability tolerance tolerance-bound manufactured manufactured-norms manufactured-times manufactured-dt manufactured-settled manufactured-cubic cavity-cubic cavity-references cavity-converged stability-closure cavity-dt cavity-corners cavity-corners-steady cavity-closures plan all)" >&2; exit 2 ;;
  esac
}
cases=("$@"); [ ${#cases[@]} -eq 0 ] || [ "${cases[0]}" = all ] && cases=(tgv tgv-fourth tgv-fine antuono antuono-fourth cavity cavity-fine hdp unpinned stability tolerance tolerance-bound manufactured manufactured-norms manufactured-times manufactured-dt manufactured-settled manufactured-cubic cavity-cubic cavity-references cavity-converged stability-closure cavity-dt cavity-corners cavity-corners-steady cavity-closures plan)
for c in "${cases[@]}"; do run_case "$c"; done
