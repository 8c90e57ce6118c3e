#!/usr/bin/env python3
"""The planner's check against the truth (docs/validation/plan-table.md), from the runs of
`scripts/validation.sh plan`: for each plan directory, the chosen setting, its predicted
and measured error and wall time, and the cheapest point of the reference sweep over the
same settings that meets the target. "Planning runs" counts the plan's sweep, its
calibration runs and any run that missed before the last.

Usage: plan-table.py SWEEP_DIR PLAN_DIR... (each PLAN_DIR from `eisph plan --run`)."""
import glob, json, os, sys


def load(p):
    with open(p) as f:
        return json.load(f)


def measured_error(m):
    if m.get("errors"):
        return m["errors"]["velocity_l2"]
    r = m.get("reference") or {}
    worst = list(r.get("max_abs_error", {}).values())
    worst += [abs(x["error"]) for x in r.get("extrema", {}).values()]
    return max(worst) if worst else float("nan")


def setting(c):
    dp = c["dp"]
    return f'{c["operators"]}, {c["scheme"]}, C {c.get("dt_factor")}, dp 1/{1 / dp:.0f}'


def plan_first(d):
    # The first try's setting and error, where it missed.
    tries = sorted(glob.glob(os.path.join(d, "run-*", "sweep.json")))
    if len(tries) < 2:
        return ""
    p = load(tries[0])["points"][0]
    return f'; first try {p["operators"]}, dp 1/{1 / p["dp"]:.0f}: {p["velocity_error"]:.2e}, missed'


def planning_seconds(d):
    total = 0.0
    tries = sorted(glob.glob(os.path.join(d, "run-*", "sweep.json")))
    for s in glob.glob(os.path.join(d, "sweep", "sweep.json")) + glob.glob(
        os.path.join(d, "calibrate-*", "sweep.json")
    ) + tries[:-1]:
        total += sum(p.get("wall_seconds") or 0.0 for p in load(s)["points"])
    return total


def main():
    sweep = load(os.path.join(sys.argv[1], "sweep.json"))
    rows = []
    for d in sys.argv[2:]:
        plan = load(os.path.join(d, "plan.json"))
        target = plan["target"]
        if "Error" not in target:
            continue
        t = target["Error"]
        k = plan.get("chosen")
        if k is None:
            rows.append(f"| {plan['profile']} | {t:g} | no setting within the limits | | | | | | | | | |")
            continue
        c = plan["candidates"][k]
        # eisph plan --run: run-1, run-2, … (a miss re-plans); the last is the chosen one.
        tries = sorted(glob.glob(os.path.join(d, "run-*", "sweep.json")))
        points = [load(t)["points"][0] for t in tries]
        last = points[-1]
        err, wall = last.get("velocity_error") or float("nan"), last.get("wall_seconds") or float("nan")
        first = plan_first(d)
        best = None
        for p in sweep["points"]:
            if p["status"] == "completed" and p.get("velocity_error") is not None and p["velocity_error"] <= t:
                if best is None or p["wall_seconds"] < best["wall_seconds"]:
                    best = p
        if best:
            bs = f'{best["operators"]}, {best.get("scheme", "euler")}, C {best.get("dt_factor")}, dp 1/{1 / best["dp"]:.0f}: {best["wall_seconds"]:.1f} s'
            ratio = f'{wall / best["wall_seconds"]:.2f}'
        else:
            bs, ratio = "none meets it", "–"
        rows.append(
            f"| {plan['profile']} | {t:g} | {setting(c)}{first} | {c['predicted_error']:.2e} | {err:.2e} | "
            f"{'yes' if err <= t else 'no'} | {c['predicted_wall_seconds']:.1f} | {wall:.1f} | "
            f"{wall / c['predicted_wall_seconds']:.2f} | {bs} | {ratio} | {planning_seconds(d):.0f} |"
        )
    print(
        "| profile | target | chosen | predicted error | measured error | met | predicted wall (s) | "
        "measured wall (s) | measured / predicted | cheapest sweep point meeting it | cost ratio | "
        "planning runs (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(r)


main()
