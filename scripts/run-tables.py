#!/usr/bin/env python3
"""Markdown tables of finished runs, from their metrics.json and profile.json:

    python3 scripts/run-tables.py cavity RUN_DIR...
    python3 scripts/run-tables.py norms RUN_DIR...

cavity: one row a cavity run: its operators, wall closure, boundary data, time scheme
(and its corner treatment, case.corners, and the time-step factor C where the runs differ
in them), dp,
status, steps, wall time, GMRES iterations a step; then the most accurate reference's max
|computed - reference| on each line and its extrema's errors (computed - reference), then
Ghia's lines beside them.

norms: one row a run with an exact solution: velocity and pressure relative errors in L2,
in L-infinity over the fluid and in L-infinity within 2h of a wall (`errors` in
metrics.json), GMRES iterations a step and wall time.

A run that did not complete gives its status and step. Below each table, the observed
order of each figure between runs of the same settings at dp and dp/2 (log2 of the error
ratio)."""
import json
import math
import os
import sys

NORMS = ["velocity_l2", "velocity_linf", "velocity_linf_near_wall",
         "pressure_l2", "pressure_linf", "pressure_linf_near_wall"]


def load(d):
    m = json.load(open(os.path.join(d, "metrics.json")))
    p = json.load(open(os.path.join(d, "profile.json")))
    ops = p.get("operators", {})
    key = (ops.get("gradient_correction", "none"), ops.get("wall_closure", "mirror"),
           p["time"].get("boundary_data", "paper"), p["time"].get("scheme", "euler"))
    corners = p["case"].get("corners", "discretised") if p["case"]["type"] == "lid_driven_cavity" else "–"
    return key + (corners,), p["particles"]["dp"], m, p["time"].get("dt_factor", 20.0)


def spacing(dp):
    n = round(1 / dp)
    return f"1/{n}" if abs(1 / dp - n) < 1e-6 * n else f"{dp:g}"


def cavity_row(m):
    its = m["solver_iterations"]
    # A run of another problem (a regularised lid) has no reference, only tables beside
    # it, marked: its differences from them are not its errors.
    r = m["reference"] or next(iter(m.get("references_beside", [])), None)
    if r is None:
        return "| | | | |", {}
    other = " (beside: another problem)" if r.get("differs") else ""
    lines = ", ".join(f"{k} {v:.4f}" for k, v in r["max_abs_error"].items())
    ext = ", ".join(f"{k} {v['error']:+.4f}" for k, v in r.get("extrema", {}).items())
    beside = "; ".join(
        b["source"].split(",")[0] + ": "
        + ", ".join(f"{k} {v:.4f}" for k, v in b["max_abs_error"].items())
        for b in m.get("references_beside", []) if b is not r)
    # Where the run ended: its time, and whether a steady state stopped it; the wall time
    # of every part of a resumed run.
    end = f"{m['end_time']:.4g}" + (", steady" if m.get("steady_state_reached") else "")
    wall = m.get("wall_seconds_total") or m["wall_seconds"]
    cells = (f"{m['steps']} (t {end}) | {wall:.0f} | {sum(its) / len(its):.1f} "
             f"| {r['source'].split(',')[0]}{other} | {lines} | {ext} | {beside}")
    if other:
        return cells, {}
    figures = {**r["max_abs_error"], **{k: abs(v["error"]) for k, v in r.get("extrema", {}).items()}}
    return cells, figures


def norms_row(m):
    e = m["errors"]
    its = m["solver_iterations"]
    cells = " | ".join("–" if e.get(k) is None else f"{e[k]:.3e}" for k in NORMS)
    cells += f" | {sum(its) / len(its):.1f} | {m['wall_seconds']:.1f}"
    return cells, {k: e[k] for k in NORMS if e.get(k)}


KINDS = {
    "cavity": ("| steps (to t) | wall s | GMRES its/step | reference | lines: max abs error "
               "| extrema: computed − reference | beside |", cavity_row),
    "norms": ("| u L2 | u L∞ | u L∞ wall | p L2 | p L∞ | p L∞ wall | GMRES its/step "
              "| wall s |", norms_row),
}

kind = sys.argv[1]
tail, row = KINDS[kind]
runs = [load(d) for d in sys.argv[2:]]
# The cavity's corner treatment (case.corners) becomes a column where the runs differ in it.
by_corners = len({key[-1] for key, *_ in runs}) > 1
runs = [(key if by_corners else key[:-1], dp, m, c) for key, dp, m, c in runs]
# Runs of several time-step factors: C (dt = dp / (C u_max)) becomes a column of the key.
by_c = len({c for *_, c in runs}) > 1
runs = [(key + ((f"{c:g}",) if by_c else ()), dp, m) for key, dp, m, c in runs]
head = ("| operators | closure | boundary data | scheme | " + ("corners | " if by_corners else "")
        + ("C | " if by_c else "") + "dp " + tail)
out = [head, "|" + "---|" * (head.count("|") - 1)]
figures = {}
for key, dp, m in sorted(runs, key=lambda r: (r[0], -r[1])):
    lead = f"| {' | '.join(key)} | {spacing(dp)} "
    if m.get("status") != "completed":
        err = (m.get("error") or "").split(";")[0]
        out.append(lead + f"| {m.get('status')} at step {m.get('failed_at_step')}: {err} "
                   + "| " * (tail.count("|") - 2) + "|")
        continue
    cells, figures[(key, dp)] = row(m)
    out.append(lead + "| " + cells + " |")
orders = []
for (key, dp), f in figures.items():
    g = next((v for (k, d), v in figures.items() if k == key and abs(d - dp / 2) < 1e-12), None)
    if g:
        o = ", ".join(f"{k} {math.log2(f[k] / g[k]):.2f}" for k in f if g.get(k) and f[k] > 0)
        orders.append(f"- {' / '.join(key)}, {spacing(dp)} → {spacing(dp / 2)}: {o}")
print("\n".join(out))
if orders:
    print("\nObserved orders (log2 of the error ratio):\n")
    print("\n".join(orders))
