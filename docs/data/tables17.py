#!/usr/bin/env python3
"""Tables of docs/reproduction.md's sections from issue 17's run folders.

    python3 docs/data/tables17.py RUNS     # RUNS: the folder holding the runs below

It reads each run's summary.json (and `diagnostics` where the run had
`run.diagnostics = true`), writes the CSVs of docs/data/ and prints the markdown tables.
Nothing here changes a number: it only gathers and formats. RUNS holds the folders that
docs/reproduction.md's commands write: gasscan, lid0.092, lid0.184, lid0.368 (sweeps),
large (sweep), large_default_s1/s2 and large_gamma_s1/s2 (runs), creep_paper and
creep_walton, creep_small_short and creep_large (sweeps), exp017 and exp017b–f, exp050 and exp050b (sweeps), and lab (run).
A folder that is absent is skipped.
"""
import csv, glob, json, math, os, sys

RUNS = sys.argv[1] if len(sys.argv) > 1 else "/work/runs"
OUT = os.path.dirname(os.path.abspath(__file__))


def summaries(pattern):
    for f in sorted(glob.glob(os.path.join(RUNS, pattern, "summary.json"))):
        yield json.load(open(f))


def d(s, k):
    v = s.get("diagnostics", {}).get(k)
    return v["mean"] if v else float("nan")


def write(name, header, rows):
    with open(os.path.join(OUT, name), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


GAS = ["fraction_above_2H", "fraction_above_4H", "vertical_temperature",
       "decay_length_over_sigma", "measured_bed_height_over_sigma"]


def gas_rows(pattern, lid):
    rows = []
    for s in summaries(pattern):
        rows.append([lid, s["frequency_hz"], s["alpha_deg"], s["state"],
                     s["omega_r"]["mean"], s["bed_height_mean_over_sigma"]] + [d(s, k) for k in GAS])
    return rows


def onsets(rows):
    """Lowest f at which each criterion holds (and holds at every higher f scanned)."""
    crit = {
        "label (mean height > H)": lambda r, prev: r[3] == "gas",
        "above 2H > 1%": lambda r, prev: r[6] > 0.01,
        "above 2H > 5%": lambda r, prev: r[6] > 0.05,
        "decay length > H/2": lambda r, prev: r[9] > 2.0,
        "T_z step > 25%": lambda r, prev: prev is not None and r[8] > 1.25 * prev[8],
    }
    out = {}
    for name, test in crit.items():
        hits = []
        for k, r in enumerate(rows):
            prev = rows[k - 1] if k > 0 else None
            hits.append(test(r, prev))
        f = None
        for k in range(len(rows)):
            if name.startswith("T_z"):
                if hits[k]:
                    f = rows[k][1]
                    break
            elif all(hits[k:]):
                f = rows[k][1]
                break
        out[name] = f
    return out


def main():
    header = ["lid_m", "frequency_hz", "alpha_deg", "state", "omega_r", "bed_height_over_sigma"] + GAS
    all_rows = gas_rows("gasscan/points/*", 0.0)
    for lid in ["0.092", "0.184", "0.368"]:
        all_rows += gas_rows(f"lid{lid}/points/*", float(lid))
    write("gas_criteria.csv", header, all_rows)
    print("### gas onset by criterion\n")
    names = None
    lines = []
    for lid in sorted({r[0] for r in all_rows}):
        for a in sorted({r[2] for r in all_rows if r[0] == lid}):
            rows = sorted([r for r in all_rows if r[0] == lid and r[2] == a], key=lambda r: r[1])
            o = onsets(rows)
            names = list(o)
            where = "open" if lid == 0 else f"lid {lid / 0.046:.0f}H"
            lines.append(f"| {where} | {a:g}° | {rows[0][1]:g}–{rows[-1][1]:g} | " +
                         " | ".join(f"{v:g}" if v else "none" for v in o.values()) + " |")
    print("| pan | α | f scanned (Hz) | " + " | ".join(names) + " |")
    print("|" + "---|" * (3 + len(names)))
    print("\n".join(lines))

    # omega_r's sensitivity: every diagnostic of the open-pan scan at a few f.
    sens = ["omega_r_r0_0.50R_h0_0.75H", "omega_r_r0_0.90R_h0_0.75H", "omega_r_r0_0.75R_h0_0.50H",
            "omega_r_r0_0.75R_h0_1.00H", "omega_r_h0_0.75_measured_H", "omega_r_pan_frame",
            "omega_r_without_a_below_1sigma", "omega_r_without_a_below_2sigma",
            "omega_r_share_of_a_below_1sigma", "omega_r_weight_median_a_over_sigma",
            "omega_t_pan_frame"]
    rows = []
    for s in summaries("gasscan/points/*"):
        rows.append([s["frequency_hz"], s["alpha_deg"], s["omega_t"]["mean"], s["omega_r"]["mean"],
                     s["omega_r"]["stderr"]] + [d(s, k) for k in sens])
    write("omega_r_sensitivity.csv", ["frequency_hz", "alpha_deg", "omega_t", "omega_r", "omega_r_stderr"] + sens, rows)
    print("\n### omega_r sensitivity\n")
    print("| f, α | ω_t | ω_r (Eq. 10) | r₀ 0.5R | r₀ 0.9R | h₀ 0.5H | h₀ 1.0H | H measured | pan frame | without a<σ | without a<2σ | share a<σ | median a/σ |")
    print("|" + "---|" * 13)
    for r in rows:
        if r[0] in (25.0, 35.0, 45.0):
            # The share of ω_r from a < σ, from the means: (ω_r − ω_r without a < σ) / ω_r
            # (the runs' per-sample ratio, the older diagnostic, blows up where ω_r
            # crosses zero); meaningless where ω_r is zero within 3 errors.
            share = f"{(r[3] - r[11]) / r[3]:.2f}" if abs(r[3]) > 3 * r[4] else "—"
            print(f"| {r[0]:g} Hz, {r[1]:g}° | {r[2]:+.2f} | {r[3]:+.2f} ± {r[4]:.2f} | " +
                  " | ".join(f"{x:+.2f}" for x in r[5:13]) + f" | {share} | {r[14]:.2f} |")

    # Large pan against N = 2175 on the same points.
    small = {}
    with open(os.path.join(OUT, "phase.csv")) as fh:
        for r in csv.DictReader(fh):
            small[(round(float(r["frequency_hz"]), 3), float(r["alpha_deg"]))] = r
    rows, agree = [], 0
    for s in summaries("large/points/*"):
        key = (round(s["frequency_hz"], 3), s["alpha_deg"])
        sm = small[key]
        same = sm["state"] == s["state"]
        agree += same
        rows.append([s["frequency_hz"], s["alpha_deg"], s["state"], s["omega_t"]["mean"],
                     s["omega_t"]["stderr"], s["omega_r"]["mean"], s["omega_r"]["stderr"],
                     s["tangential"], sm["state"], sm["omega_t"], sm["omega_r"], sm["tangential"],
                     s["events"], s["wall_seconds"]])
    if rows:
        write("large_vs_small.csv", ["frequency_hz", "alpha_deg", "state_15000", "omega_t_15000",
              "omega_t_stderr_15000", "omega_r_15000", "omega_r_stderr_15000", "tangential_15000",
              "state_2175", "omega_t_2175", "omega_r_2175", "tangential_2175", "events_15000",
              "wall_seconds_15000"], rows)
        print(f"\n### large pan: {agree} of {len(rows)} states agree\n")
        print("| f (Hz) | α | N = 15 000: state (tangential) | ω_t | ω_r | N = 2175: state (tangential) | ω_t | ω_r |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]:.1f} | {r[1]:g} | {r[2]} ({r[7]}) | {r[3]:+.2f} | {r[5]:+.2f} | {r[8]} ({r[11]}) | {float(r[9]):+.2f} | {float(r[10]):+.2f} |")

    # Single runs: the large pan's default point, with and without the matched edge lift.
    print("\n### single runs\n")
    print("| run | state | ω_t (rad/s) | ω_r (rad/s) | mean height (σ) | ω_r, pan frame | ω_t, pan frame | events | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ["large_default_s1", "large_default_s2", "large_gamma_s1", "large_gamma_s2"]:
        for s in summaries(name):
            print(f"| {name} | {s['state']} | {s['omega_t']['mean']:+.3f} ± {s['omega_t']['stderr']:.3f} | "
                  f"{s['omega_r']['mean']:+.3f} ± {s['omega_r']['stderr']:.3f} | {s['bed_height_mean_over_sigma']:.2f} | "
                  f"{d(s, 'omega_r_pan_frame'):+.3f} | {d(s, 'omega_t_pan_frame'):+.3f} | {s['events']} | {s['wall_seconds']:.0f} |")

    # 5 Hz creep under the two bottom laws, with the heap's orientation block by block.
    # The heap sloshes with the orbit, so its azimuth is compared at a fixed orbit phase:
    # blocks one period apart (4 blocks of 50 ms at 5 Hz); the turn is the mean over the
    # phases of (last − first) per second, its spread the phases' standard deviation.
    rows = []
    for law in ["paper", "walton"]:
        for s in summaries(f"creep_{law}/points/*"):
            b = s.get("diagnostics_blocks", {})
            xs, ys = b.get("upper_half_x_over_sigma", []), b.get("upper_half_y_over_sigma", [])
            az = [math.degrees(math.atan2(y, x)) for x, y in zip(xs, ys)]
            off = [math.hypot(x, y) for x, y in zip(xs, ys)]
            per = round((1.0 / s["frequency_hz"]) / (1.0 / len(az))) if az else 0
            turns = []
            for ph in range(per):
                seq = az[ph::per]
                if len(seq) > 1:
                    turn = sum(((q - p + 180) % 360 - 180) for p, q in zip(seq, seq[1:]))
                    turns.append(turn / ((len(seq) - 1) * per / len(az)))
            mean_turn = sum(turns) / len(turns) if turns else float("nan")
            sd_turn = (sum((t - mean_turn) ** 2 for t in turns) / (len(turns) - 1)) ** 0.5 if len(turns) > 1 else float("nan")
            rows.append([law, s["alpha_deg"], s["state"], s["omega_r"]["mean"], s["omega_r"]["stderr"],
                         s["omega_t"]["mean"], s["omega_t"]["stderr"],
                         sum(off) / len(off) if off else float("nan"), mean_turn, sd_turn,
                         s["events"], s["wall_seconds"]])
    if rows:
        write("creep.csv", ["bottom_law", "alpha_deg", "state", "omega_r", "omega_r_stderr", "omega_t",
              "omega_t_stderr", "heap_offset_over_sigma", "heap_turn_deg_per_s",
              "heap_turn_spread_deg_per_s", "events", "wall_seconds"], rows)
        print("\n### creep\n")
        print("| bottom law | α | state | ω_r (rad/s) | ω_t (rad/s) | heap offset (σ) | heap turn (°/s) | events |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]:g}° | {r[2]} | {r[3]:+.3f} ± {r[4]:.3f} | {r[5]:+.3f} ± {r[6]:.3f} | {r[7]:.2f} | {r[8]:+.0f} ± {r[9]:.0f} | {r[10]/1e6:.0f} M |")

    # The creep against N: the small and the large pan at 5 Hz, the same short protocol.
    rows = []
    for name, n in [("creep_small_short", 2175), ("creep_large", 15000)]:
        for s in summaries(f"{name}/points/*"):
            rows.append([n, s["alpha_deg"], s["state"], s["omega_r"]["mean"], s["omega_r"]["stderr"],
                         s["omega_t"]["mean"], s["omega_t"]["stderr"], s["events"], s["cpu_seconds"]])
    if rows:
        write("creep_n.csv", ["n", "alpha_deg", "state", "omega_r", "omega_r_stderr", "omega_t",
              "omega_t_stderr", "events", "cpu_seconds"], rows)
        print("\n### creep N\n")
        print("| N | α | state | ω_r (rad/s) | ω_t (rad/s) | events | CPU (s) |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]:g}° | {r[2]} | {r[3]:+.3f} ± {r[4]:.3f} | {r[5]:+.3f} ± {r[6]:.3f} | {r[7]/1e6:.0f} M | {r[8]:.0f} |")

    # The laboratory pan.
    rows = []
    for pat, ac in [("exp017/points/*", 0.17), ("exp017b/points/*", 0.17), ("exp017c/points/*", 0.17), ("exp017d/points/*", 0.17), ("exp017e/points/*", 0.17), ("exp017f/points/*", 0.17), ("exp050/points/*", 0.5), ("exp050b/points/*", 0.5), ("exp050c/points/*", 0.5), ("exp050d/points/*", 0.5), ("exp050e/points/*", 0.5), ("lab", 0.17)]:
        for s in summaries(pat):
            rows.append([ac, s["frequency_hz"], s["alpha_deg"], s["state"], s["tangential"],
                         s["omega_t"]["mean"], s["omega_t"]["stderr"], s["omega_r"]["mean"],
                         s["omega_r"]["stderr"], s["bed_height_mean_over_sigma"], s["events"],
                         s["wall_seconds"], s["cpu_seconds"], s["sim_time"]])
    # By A_c, f and α; the full-protocol run last.
    rows.sort(key=lambda r: (r[13] > 1.0, r[0], r[1], r[2]))
    if rows:
        write("experiment.csv", ["orbit_over_sigma", "frequency_hz", "alpha_deg", "state", "tangential",
              "omega_t", "omega_t_stderr", "omega_r", "omega_r_stderr", "bed_height_over_sigma",
              "events", "wall_seconds", "cpu_seconds", "sim_time"], rows)
        print("\n### experiment perf\n")
        # No peak RSS: the runs predate the memory fix, so their RSS says nothing now.
        print("| A_c/σ | f (Hz) | α | events | CPU (s) | events per CPU-s | events per simulated s | wall (s) |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]:g} | {r[2]:g} | {r[10]/1e6:.0f} M | {r[12]:.0f} | {r[10]/r[12]/1e6:.2f} M | {r[10]/r[13]/1e8:.1f}·10⁸ | {r[11]:.0f} |")
        print("\n### experiment\n")
        print("| A_c/σ | f (Hz) | α | simulated (s) | state | tangential | ω_t (rad/s) | ω_r (rad/s) | mean height (σ) | events | CPU |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]:g} | {r[2]:g} | {r[13]:g} | {r[3]} | {r[4]} | {r[5]:+.3f} ± {r[6]:.3f} | {r[7]:+.3f} ± {r[8]:.3f} | {r[9]:.2f} | {r[10]/1e6:.0f} M | {r[12]:.0f} s |")


main()
