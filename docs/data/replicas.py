#!/usr/bin/env python3
"""The replica spread against the block error, by regime (issue 31).

Reads a replicated sweep's phase.csv (panflow sweep collect DIR [--replica0 TABLE]) and
prints, per regime, the ratio of the replicas' standard deviation to their mean block
error, pooled over the regime's points as sqrt(mean sd^2 / mean block^2), for omega_t and
omega_r, with the points and the mixed ones. A ratio near 1 means the block errors tell
the run-to-run spread; above 1, they are too short by that factor.

  usage: python3 docs/data/replicas.py DIR/phase.csv
"""

import csv
import math
import sys


def regime(row):
    if float(row["frequency_hz"]) == 5.0:
        return "5 Hz creep"
    state = row["state"]
    return "toroidal" if state.startswith("toroidal") else state


def main(path):
    rows = list(csv.DictReader(open(path)))
    by = {}
    for r in rows:
        k = int(r["replicas"])
        if k < 2:
            continue
        g = by.setdefault(regime(r), {"n": 0, "mixed": 0, "t": [0.0, 0.0], "r": [0.0, 0.0]})
        g["n"] += 1
        g["mixed"] += float(r["state_agreement"]) < 1.0
        for q in ("t", "r"):
            # The row's error is sd/sqrt(K): the replicas' sd back from it.
            sd = float(r[f"omega_{q}_stderr"]) * math.sqrt(k)
            block = float(r[f"omega_{q}_block_stderr"])
            g[q][0] += sd * sd
            g[q][1] += block * block
    print("| regime | points | mixed | ω_t: replica sd / block error | ω_r: replica sd / block error |")
    print("|---|---|---|---|---|")
    for name in ("heap", "toroidal", "gas", "5 Hz creep"):
        g = by.get(name)
        if not g:
            continue
        ratio = lambda q: math.sqrt(g[q][0] / g[q][1]) if g[q][1] > 0 else float("nan")
        print(f"| {name} | {g['n']} | {g['mixed']} | {ratio('t'):.2f} | {ratio('r'):.2f} |")


main(sys.argv[1])
