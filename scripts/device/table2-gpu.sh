#!/usr/bin/env bash
# Table 2 and the memory checkpoints of a 2D run with N = 4 partitions on one GPU under MPS
# (1,004,004 particles, 20 steps, tolerance 1e-12). Copies the reports to $OUT.
set -uo pipefail
source "$(dirname "$0")/env.sh"
python3 - <<'PY'
import json
v = json.load(open("profiles/tgv2d.json"))
v.update(name="table2-gpu")
v["particles"]["dp"] = 0.001
v["time"]["end_time"] = 0.001
v["output"] = {"lines": False, "progress": "never"}
json.dump(v, open("/tmp/table2-gpu.json", "w"))
PY
scripts/mps-run.sh mpirun --bind-to none -np 4 eisph run /tmp/table2-gpu.json \
  --backend cuda --out /tmp/table2-gpu --force --quiet 2>&1 | tail -3
for f in timing.md memory.md memory.svg metrics.json; do
  cp /tmp/table2-gpu/$f "${OUT:-/tmp}/table2-$f" 2>/dev/null
done
cat /tmp/table2-gpu/timing.md; grep peak /tmp/table2-gpu/memory.md
