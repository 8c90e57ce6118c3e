#!/usr/bin/env python3
"""The live set of a cuda-alloc-trace.c log by caller: at its highest and in the main loop.

    alloc-report.py LOG PARTICLES [TITLE]

The main loop is taken as the live set after the log's last allocation: the solves
allocate nothing above the threshold once the first has made its work buffers, and after
it come only the tear-down's frees. Bytes a particle per caller, largest first; "below the
log's threshold" is what the running total holds beyond the listed allocations.
"""
import sys

log, n = sys.argv[1], int(sys.argv[2])
title = sys.argv[3] if len(sys.argv) > 3 else log
events = []  # (kind, ptr, bytes, total, chain)
for line in open(log):
    f = line.split()
    if f[0] == "a" and len(f) >= 6:
        events.append(("a", f[2], int(f[3]), int(f[4]), f[5]))
    elif f[0] == "f" and len(f) >= 5:
        events.append(("f", f[2], int(f[3]), int(f[4]), None))
if not events:
    sys.exit(f"{log}: no events")


def live_at(k):
    """Listed allocations alive after event k, by caller chain."""
    alive = {}
    for kind, p, b, _, chain in events[: k + 1]:
        if kind == "a":
            alive[p] = (b, chain)
        else:
            alive.pop(p, None)
    by = {}
    for b, chain in alive.values():
        by[chain] = by.get(chain, 0) + b
    return by


def table(k, what):
    by = live_at(k)
    total = events[k][3]
    listed = sum(by.values())
    print(f"\n{what}: {total / 2**20:,.0f} MiB through the CUDA runtime = {total / n:,.0f} B a particle\n")
    print("| caller (innermost first) | MiB | B a particle |")
    print("|---|---|---|")
    for chain, b in sorted(by.items(), key=lambda x: -x[1]):
        if b / n >= 0.5:
            print(f"| `{chain}` | {b / 2**20:,.1f} | {b / n:,.1f} |")
    print(f"| below the log's threshold | {(total - listed) / 2**20:,.1f} | {(total - listed) / n:,.1f} |")


last_a = max(i for i, e in enumerate(events) if e[0] == "a")
peak = max(range(len(events)), key=lambda i: events[i][3])
print(f"# {title}: {n:,} particles")
table(peak, "At the highest point")
table(last_a, "In the main loop (after the last allocation)")
