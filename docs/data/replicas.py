#!/usr/bin/env python3
"""The replica spread against the block error, by regime, and the steady test calibrated
by it (issue 31).

Reads a replicated sweep's phase.csv (panflow sweep collect DIR [--replica0 TABLE]) and
prints, per regime, the ratio of the replicas' standard deviation to their mean block
error, pooled over the regime's points as sqrt(mean sd^2 / mean block^2), for omega_t and
omega_r, with the points and the mixed ones. A ratio near 1 means the block errors tell
the run-to-run spread; above 1, they are too short by that factor.

Given the sweep's runs.csv too, it judges each run's steadiness again with that ratio:
summary.json's test asks the halves of the span to agree within 3 block errors
(observe::blocks::STEADY_WITHIN), which over-flags where the block errors are short; here
they must agree within 3 block errors times the regime's ratio. It prints, per regime, the
runs with a drift, how many each test flags, and the points the calibrated test flags.

  usage: python3 docs/data/replicas.py DIR/phase.csv [DIR/runs.csv]
"""

import csv
import math
import sys

STEADY_WITHIN = 3.0
REGIMES = ("heap", "toroidal", "gas", "5 Hz creep")


def regime(row):
    if float(row["frequency_hz"]) == 5.0:
        return "5 Hz creep"
    state = row["state"]
    return "toroidal" if state.startswith("toroidal") else state


def ratios(rows):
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
    for g in by.values():
        for q in ("t", "r"):
            g[f"ratio_{q}"] = math.sqrt(g[q][0] / g[q][1]) if g[q][1] > 0 else float("nan")
    return by


def steadiness(by, points, runs):
    """Each run's drifts against 3 block errors and against 3 calibrated ones; a run is
    put in its point's regime (the point's label), as its errors are."""
    point_regime = {(r["frequency_hz"], r["alpha_deg"]): regime(r) for r in points}
    counts = {name: [0, 0, 0] for name in REGIMES}
    flagged = []
    for r in runs:
        z = [float(r[f"omega_{q}_drift_sigmas"]) for q in ("t", "r")]
        if any(math.isnan(x) for x in z):
            continue
        name = point_regime[(r["frequency_hz"], r["alpha_deg"])]
        g = by[name]
        c = counts[name]
        c[0] += 1
        c[1] += any(abs(x) > STEADY_WITHIN for x in z)
        calibrated = [z[0] / g["ratio_t"], z[1] / g["ratio_r"]]
        if any(abs(x) > STEADY_WITHIN for x in calibrated):
            c[2] += 1
            flagged.append((r, calibrated))
    print()
    print("| regime | runs with a drift | unsteady within 3 block errors | within 3 × the ratio |")
    print("|---|---|---|---|")
    for name in REGIMES:
        if counts[name][0]:
            n, raw, cal = counts[name]
            print(f"| {name} | {n} | {raw} | {cal} |")
    print()
    for r, (zt, zr) in flagged:
        print(
            f"- {float(r['frequency_hz']):.2f} Hz, {float(r['alpha_deg']):.0f}°, replica "
            f"{r['replica']} ({r['state']}): ω_t {zt:+.1f}, ω_r {zr:+.1f} calibrated errors"
        )


def main(path, runs_path=None):
    rows = list(csv.DictReader(open(path)))
    by = ratios(rows)
    print("| regime | points | mixed | ω_t: replica sd / block error | ω_r: replica sd / block error |")
    print("|---|---|---|---|---|")
    for name in REGIMES:
        g = by.get(name)
        if g:
            print(f"| {name} | {g['n']} | {g['mixed']} | {g['ratio_t']:.2f} | {g['ratio_r']:.2f} |")
    if runs_path:
        steadiness(by, rows, list(csv.DictReader(open(runs_path))))


main(*sys.argv[1:3])
