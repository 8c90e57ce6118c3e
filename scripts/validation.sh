#!/usr/bin/env bash
# Regenerate docs/validation/ on the CPU: `scripts/validation.sh CASE…` with CASE one of
# tgv antuono cavity hdp unpinned (or all). Runs go to runs/validation/, reports and
# figures to docs/validation/. Times on the 2-core dev machine: tgv 50 min (dp 0.0025 is
# 43 of them), antuono 12 min, cavity 12 min, hdp 1 min, unpinned 2 min.
# The 3D cavity runs on the GPU machine: scripts/device/cavity3d.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
E=${EISPH:-target/release/eisph}
[ -x "$E" ] || cargo build --release
R2=1.4142135623730951 R3=1.7320508075688772
run_case() {
  case "$1" in
  tgv)  # Fig. 7 and 8: 2D Taylor-Green, Re 1000, t = 1, dp 0.04 ... 0.0025
    $E sweep profiles/validation/tgv2d-t1.json --dp 0.04,0.02,0.01,0.005,0.0025 \
      --out runs/validation/tgv2d-t1
    $E report runs/validation/tgv2d-t1/*/ --out docs/validation/tgv2d-t1 ;;
  antuono)  # Fig. 10: 3D Antuono, Re 50, t = 1, h/dp = sqrt 2 against sqrt 3
    $E sweep profiles/validation/antuono-t1.json --dp 0.05,0.04,0.03125,0.025 \
      --h-over-dp $R2,$R3 --out runs/validation/antuono-t1
    $E report runs/validation/antuono-t1/*/ --out docs/validation/antuono-t1 ;;
  cavity)  # 2D cavity, Re 100 and 1000, dp 1/64, against Ghia et al. (1982)
    for re in 100 1000; do
      $E run profiles/validation/ldc2d-re$re.json --out runs/validation/ldc2d/re$re --force --quiet
    done
    $E report runs/validation/ldc2d/re100 runs/validation/ldc2d/re1000 --out docs/validation/ldc2d ;;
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
  *) echo "validation: unknown case $1 (tgv antuono cavity hdp unpinned all)" >&2; exit 2 ;;
  esac
}
cases=("$@"); [ ${#cases[@]} -eq 0 ] || [ "${cases[0]}" = all ] && cases=(tgv antuono cavity hdp unpinned)
for c in "${cases[@]}"; do run_case "$c"; done
