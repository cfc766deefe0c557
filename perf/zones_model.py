#!/usr/bin/env python3
"""Issue 30's prediction, written before the synchronisation is built: what supersteps
(scheme a) and bounded lag (scheme b, and the mix) would give on P threads, from the
zones' own counts on one thread (perf/zones.md) and the trace model's conflict rates
(perf/sectors.md). Costs are in serial events; every input is named where it comes from.
usage: perf/zones_model.py [WAIT_NS] [EVENT_NS]
"""
import math
import sys

wait_ns = float(sys.argv[1]) if len(sys.argv) > 1 else 225.0  # perf/wait_cost.rs, one spinning wait
event_ns = float(sys.argv[2]) if len(sys.argv) > 2 else 1190.0  # box 256 000: 8.4e5 events/CPU-s
w = wait_ns / event_ns
c_i = 1.055  # the gate: an interior event in serial events (perf/ab.py, perf/zones.md)
eta = 0.9  # threads that do not share a memory bus badly (perf/parallel.md's hopeful figure)

# Measured with the zones on one thread (perf/zones.md): events per superstep E, border
# fraction b; and the trace model's conflicts per event at lags 64 / 256 (perf/sectors.md).
rows = [
    # name, P, E, b, conflicts at lag 64, at lag 256 (None: not traced)
    ("box 256 000", 2, 7.27, 0.165, 0.0002, 0.0006),
    ("box 256 000", 8, 4.12, 0.418, 0.0016, 0.0063),
    ("box 10^6", 2, 10.84, 0.103, 0.0000, 0.0001),
    ("box 10^6", 8, 4.98, 0.278, 0.0003, 0.0010),
    ("laboratory pan", 2, 9.8, 0.113, 0.0013, 0.0047),
    ("laboratory pan", 8, 4.0, 0.469, None, None),
    ("large pan", 2, 11.4, 0.097, 0.0011, 0.0035),
    ("large pan", 8, 4.3, 0.380, None, None),
]


def expected_max_poisson(lam, p):
    """E[max of p independent Poisson(lam)] (the slowest sector's interior in a superstep)."""
    if lam <= 0:
        return 0.0
    top = int(lam + 12 * math.sqrt(lam) + 20)
    cdf, pmf, out = 0.0, math.exp(-lam), 0.0
    for k in range(top + 1):
        cdf += pmf
        out += 1.0 - cdf**p  # E[max] = sum over k >= 0 of P(max > k)
        pmf *= lam / (k + 1)
    return out


print(f"wait {wait_ns:.0f} ns = {w:.3f} serial events; interior event {c_i} serial events\n")
print("| system | P | (a) events per sync | (a) predicted | (b) lag 64: repair by span, per event | (b) predicted | mix: border events at c_j = 2.3 / 1.3 |")
print("|---|---|---|---|---|---|---|")
for name, p, e, b, v64, v256 in rows:
    lam = (1 - b) * e / p
    t_a = expected_max_poisson(lam, p) * c_i + b * e + 2 * w
    s_a = e / t_a
    if v64 is not None:
        # Bounded lag, a violation repaired by restoring the epoch and redoing its span
        # serially: an epoch of lag events on each of P sectors, redone at twice its cost.
        repair = v64 * (64 * p) * 2
        s_b = p * eta / (c_i + repair)
        rb = f"{repair:.3f}"
        sb = f"{s_b:.2f}"
    else:
        rb, sb = "not traced", "—"
    # The mix: interior on the serial code, the zone and the rim one cell beyond it
    # (z = 1.5 b) journaled at c_j serial events, undo what was reached (1-2 events per
    # conflict: negligible at these rates).
    z = min(1.0, 1.5 * b)
    mix = [p * eta / (c_i * (1 - z) + z * cj) for cj in (2.3, 1.3)]
    print(f"| {name} | {p} | {e:.1f} | {s_a:.2f} | {rb} | {sb} | {mix[0]:.2f} / {mix[1]:.2f} |")


# --- After the threads were built (perf/zones.md, "On threads") --------------------------
# Supersteps as measured on 2 threads, the 256 000 box: each parallel phase costs the
# caller o serial events of hand-over (dispatch 0.40 us, collect 0.37 us, two gate
# passes ~0.2 us each, at 1.67 us per event in that run), and a border event on the
# caller costs c_b serial events (its zone spheres were last written on the other core).
# With o = 0.7 and c_b = 1.5 the model gives 1.14 for that box, where 1.0-1.2 was
# measured. Below: the same model over P threads and N spheres, the border fraction
# scaled from the measured ones as the zone's surface over the sector's volume
# (b ~ s(P) N^(-1/3), s from the k-d cut's seams: 2 slabs 1, 4 sectors 1.87, 8 2.6,
# 16 about 3.4 by the same step), and E b ~ 1.2 border events per superstep (measured
# 1.1-1.7).
o, c_b = 0.7, 1.5
seams = {2: 1.0, 4: 1.87, 8: 2.6, 16: 3.4}
print("\nSupersteps on threads, as measured (o = 0.7, c_b = 1.5):\n")
print("| N | " + " | ".join(f"P = {p}" for p in seams) + " |")
print("|---|" + "---|" * len(seams))
for n in (1e5, 1e6, 1e7):
    cells = []
    for p, s in seams.items():
        b = min(0.95, 0.165 * s * (n / 256000) ** (-1 / 3))
        e = 1.2 / b
        lam = (1 - b) * e / p
        t = expected_max_poisson(lam, p) * 1.0 + o + b * e * c_b
        cells.append(f"{e / t:.2f} (b {b:.2f})")
    print(f"| {n:.0e} | " + " | ".join(cells) + " |")
