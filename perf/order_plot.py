#!/usr/bin/env python3
"""perf/order_decay.csv as a plain SVG (no plotting library on the machine): CPU
nanoseconds per event against the events run, one line per sitting and mode.
    usage: python3 perf/order_plot.py [perf/order_decay.csv] [perf/order_decay.svg]"""
import csv
import sys

src = sys.argv[1] if len(sys.argv) > 1 else "perf/order_decay.csv"
dst = sys.argv[2] if len(sys.argv) > 2 else "perf/order_decay.svg"
series = {}
for r in csv.DictReader(open(src)):
    key = f"sitting {r['sitting']}, {r['mode']}"
    series.setdefault(key, []).append((float(r["events"]), float(r["ns_per_event"])))
w, h, m = 640, 400, 60
x_max = max(x for s in series.values() for x, _ in s)
y_lo, y_hi = 900.0, 1500.0
X = lambda x: m + (w - 2 * m) * x / x_max
Y = lambda y: h - m - (h - 2 * m) * (y - y_lo) / (y_hi - y_lo)
colours = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e"]
out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
       f'<rect width="{w}" height="{h}" fill="white"/>',
       f'<line x1="{m}" y1="{h - m}" x2="{w - m}" y2="{h - m}" stroke="black"/>',
       f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="black"/>']
for k in range(0, 11, 2):
    x = k * x_max / 10
    out.append(f'<text x="{X(x)}" y="{h - m + 16}" text-anchor="middle">{x / 1e7:.0f}</text>')
for y in range(900, 1501, 100):
    out.append(f'<text x="{m - 6}" y="{Y(y) + 4}" text-anchor="end">{y}</text>')
    out.append(f'<line x1="{m}" y1="{Y(y)}" x2="{w - m}" y2="{Y(y)}" stroke="#ddd"/>')
out.append(f'<text x="{w / 2}" y="{h - 15}" text-anchor="middle">events run (10⁷)</text>')
out.append(f'<text x="15" y="{h / 2}" transform="rotate(-90 15 {h / 2})" text-anchor="middle">CPU ns per event (stretches of 10⁷)</text>')
out.append(f'<text x="{w / 2}" y="25" text-anchor="middle">box N = 1 000 188, η = 0.45: renumbering along the curve</text>')
for k, (name, pts) in enumerate(series.items()):
    c = colours[k % len(colours)]
    path = " ".join(f"{X(x):.1f},{Y(y):.1f}" for x, y in pts)
    out.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="2"/>')
    out.append(f'<text x="{w - m - 150}" y="{m + 16 * k}" fill="{c}">{name}</text>')
out.append("</svg>")
open(dst, "w").write("\n".join(out) + "\n")
