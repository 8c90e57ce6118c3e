# Small-problem GPU solve latency: tgv2d dp 0.0025 (165,649 particles), 1e-12, 200 steps,
# Part of session.sh L; names its runs lat-<knob> in $OUT.
# the sweep's device settings, one knob at a time.
source .dist/env.sh
nvidia-smi --query-gpu=name --format=csv,noheader
for var in direct keep_t ij in_place; do
python3 - $var <<'PY'
import json, sys
var = sys.argv[1]
v = json.load(open("profiles/tgv2d.json"))
v["name"] = f"lat-{var}"
v["particles"]["dp"] = 0.0025
v["time"]["end_time"] = 200 * 0.0025 / 20
s = v["solver"]
s["location"] = "device"
s["amg"] = {"coarsening": "pmis", "interpolation": "extended_i", "smoother": "l1_jacobi", "relax_order": 0,
            "keep_transpose": var == "keep_t"}
s["assembly"] = {"keep_t": "direct"}.get(var, var)
json.dump(v, open(f"/tmp/lat-{var}.json", "w"))
PY
EISPH_HYPRE=$EISPH_HYPRE_CUDA timeout 40 eisph run /tmp/lat-$var.json --backend cuda --out /tmp/lat-$var --force --quiet > $OUT/lat-$var.log 2>&1
echo "$var rc $?: $(python3 -c "import json;m=json.load(open('/tmp/lat-$var/metrics.json'));print('steps',m['steps'],'main',round(m['main_loop_seconds'],3),'ms/step',round(1e3*m['main_loop_seconds']/m['steps'],2),'its',sum(m['solver_iterations'])/m['steps'])")"
cp /tmp/lat-$var/timing.md $OUT/lat-$var-timing.md 2>/dev/null
done
head -40 $OUT/lat-direct-timing.md
