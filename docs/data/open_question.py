#!/usr/bin/env python3
"""Gather issue 24's controlled runs (docs/data/open_question.sh) into one table.

usage: docs/data/open_question.py OUT [PAPER] > docs/data/open_question.csv
       docs/data/open_question.py --markdown docs/data/open_question.csv   # the page's tables
       docs/data/open_question.py --replicas OUT > docs/data/open_question_replicas.csv
       docs/data/open_question.py --replica-markdown docs/data/open_question_replicas.csv

--replicas gathers docs/data/open_question_replicas.sh's sweeps (OUT/{paper,lab}-{drive},
three replicas each) with each run's replica index and its steadiness (summary.json's
drifts between the halves of the span, in their errors, Ψ's net flux among them);
--replica-markdown gives the page's table: per point and drive, each measure's mean over
the replicas with the standard error from their spread (pooled over the point's drives:
two degrees of freedom a drive; never below the runs' block errors), each run's steadiness strict and calibrated by that
spread, and each beating drive against the pure one in units of the two errors combined.

One row per run (depth × drive × α; then the run folder PAPER, if given, as depth
"paper": the paper's own point, configs/paper.toml), from each point's summary.json,
surface_waves.json and stream_function.json. Heights in σ, velocities in m/s, Ψ in
particles per second. Over the three rings and the modes m = 1..8 of the surface height:

- half_*, free_*, beat_*, advected_*: the strongest resolved spectral peak of each kind
  (see kind(): at half a drive harmonic, free, a beat's sideband, carried by the bed's
  rotation; those fixed in the orbit's frame or at a drive harmonic are the drive's own
  response and left out); amplitude_floor the median over rings and modes of the
  amplitude a wave needs to be resolved.
- sector_lab_* / sector_orbit_*: the mode whose time mean stands out most from its error
  (m = 1 excluded in the orbit's frame: that is the heap the drive carries round), with
  its lifetime in that frame (+: a lower bound, the longest lag looked at).
- roll_*: the stream function's roll cells, the strongest and the second.
"""
import csv
import math
import json
import os
import sys

SIGMA = 0.0115
DEPTHS = ["shallow", "deep", "lab"]
DRIVES = ["pure", "beat1", "beat4"]
COLUMNS = [
    "depth", "drive", "beat_frequency_hz", "alpha_deg", "n", "radius_over_sigma", "depth_over_sigma",
    "state", "omega_r", "omega_r_stderr", "omega_t", "omega_t_stderr",
    "heap_m1_orbit_sigma", "heap_m1_orbit_stderr_sigma",
    *[f"{k}_{c}" for k in ("half", "free", "beat", "advected")
      for c in ("ring", "m", "hz", "amplitude_sigma", "amplitude_stderr_sigma", "asymmetry")],
    "amplitude_floor_sigma",
    "sector_lab_ring", "sector_lab_m", "sector_lab_sigma", "sector_lab_stderr_sigma",
    "sector_lab_resolved", "sector_lab_lifetime_s",
    "sector_orbit_ring", "sector_orbit_m", "sector_orbit_sigma", "sector_orbit_stderr_sigma",
    "sector_orbit_resolved",
    "vtheta_lab_ring", "vtheta_lab_m", "vtheta_lab", "vtheta_lab_stderr", "vtheta_lab_resolved",
    "roll_cells", "roll_main_top_flows", "roll_main_psi", "roll_main_psi_stderr",
    "roll_main_rho_over_r", "roll_main_zeta_over_h",
    "roll_second_top_flows", "roll_second_strength", "roll_second_rho_over_r",
    "roll_second_zeta_over_h", "psi_continuity", "psi_top_flux_sigmas",
    "events", "final_state_hash",
]
STEADY_COLUMNS = [
    "steady", "omega_t_drift_sigmas", "omega_r_drift_sigmas", "psi_net_flux", "psi_net_flux_stderr",
    "psi_net_flux_drift_sigmas",
]
REPLICA_COLUMNS = ["replica", *COLUMNS, *STEADY_COLUMNS]


def lifetime(life):
    if life is None:
        return ""
    if life["lower_bound"]:
        return f"{life['seconds']:.3f}+"
    spread = life.get("spread")
    return f"{life['seconds']:.3f}" + (f" ± {spread:.3f}" if spread is not None else "")


def kind(peak, m, drive_hz, beat_hz, omega_t, df):
    """What a resolved peak of mode m is, in this order: fixed in the orbit's frame
    (m f_drive) or at another drive harmonic, with the line's skirt (2.5 bins); a pattern
    carried round by the bed's mean rotation (m ω_t / 2π, 2.5 bins); half a harmonic
    (f/2, one bin); a beat's sideband (m f_drive + j f_beat, |j| <= 2, or ±f_beat, one
    bin); free."""
    f = peak["frequency_hz"]
    near = lambda x, bins: abs(f - x) <= bins * df
    if peak["locked_to_orbit"] or near(m * drive_hz, 2.5):
        return "locked"
    if any(near(j * drive_hz, 2.5) for j in range(-4, 5) if j != 0):
        return "harmonic"
    if near(m * omega_t / (2 * math.pi), 2.5):
        return "advected"
    if any(near((j + 0.5) * drive_hz, 1) for j in range(-4, 4)):
        return "half"
    if beat_hz > 0 and (
        any(near(m * drive_hz + j * beat_hz, 1) for j in (-2, -1, 1, 2))
        or near(beat_hz, 1) or near(-beat_hz, 1)
    ):
        return "beat"
    return "free"


def best_sector(rings, field, frame, skip_m1):
    best = None
    for r, ring in enumerate(rings):
        for mode in ring["fields"][field]["modes"]:
            if skip_m1 and mode["m"] == 1:
                continue
            p = mode[frame]
            z = p["amplitude"] / p["stderr"] if p["stderr"] > 0 else 0.0
            if best is None or z > best[0]:
                best = (z, r, mode)
    return best


def row(point, depth, drive):
    s = json.load(open(os.path.join(point, "summary.json")))
    w = json.load(open(os.path.join(point, "surface_waves.json")))
    st = json.load(open(os.path.join(point, "stream_function.json")))
    cfg = open(os.path.join(point, "config.toml")).read()
    beat_hz = 0.0
    for line in cfg.splitlines():
        if line.startswith("beat_hz"):
            beat_hz = float(line.split("=")[1])
    if s.get("alpha_deg") is None:
        raise SystemExit(f"{point}: no alpha_deg")
    rings = w["rings"]
    f = rings[0]["fields"][0]["frequencies_hz"]
    df = f[1] - f[0]
    drive_hz = w["drive_hz"]
    out = {
        "depth": depth, "drive": drive, "beat_frequency_hz": beat_hz, "alpha_deg": s["alpha_deg"],
        "n": s["n"] if "n" in s else "", "radius_over_sigma": "",
        "depth_over_sigma": round(s["layer_depth_over_sigma"], 3), "state": s["state"],
        "omega_r": s["omega_r"]["mean"], "omega_r_stderr": s["omega_r"]["stderr"],
        "omega_t": s["omega_t"]["mean"], "omega_t_stderr": s["omega_t"]["stderr"],
        "events": s["events"], "final_state_hash": s["final_state_hash"],
    }
    for line in cfg.splitlines():
        if line.startswith("n ="):
            out["n"] = int(line.split("=")[1])
        if line.startswith("radius_over_sigma"):
            out["radius_over_sigma"] = float(line.split("=")[1])
    heap = rings[2]["fields"][0]["modes"][0]["orbit"]
    out["heap_m1_orbit_sigma"] = heap["amplitude"] / SIGMA
    out["heap_m1_orbit_stderr_sigma"] = heap["stderr"] / SIGMA
    found = {"free": None, "beat": None, "half": None, "advected": None}
    floors = []
    for r, ring in enumerate(rings):
        for mode in ring["fields"][0]["modes"]:
            floors.append(mode["amplitude_floor"])
            for p in mode["peaks"]:
                k = kind(p, mode["m"], drive_hz, beat_hz, s["omega_t"]["mean"], df)
                if k in found and (found[k] is None or p["amplitude"] > found[k][2]["amplitude"]):
                    found[k] = (r, mode["m"], p)
    floors.sort()
    out["amplitude_floor_sigma"] = floors[len(floors) // 2] / SIGMA
    for key in found:
        if found[key]:
            r, m, p = found[key]
            out.update({f"{key}_ring": r, f"{key}_m": m, f"{key}_hz": p["frequency_hz"],
                        f"{key}_amplitude_sigma": p["amplitude"] / SIGMA,
                        f"{key}_amplitude_stderr_sigma": p["amplitude_stderr"] / SIGMA,
                        f"{key}_asymmetry": p["asymmetry"]})
    for frame, key, skip in [("lab", "sector_lab", False), ("orbit", "sector_orbit", True)]:
        _, r, mode = best_sector(rings, 0, frame, skip)
        p = mode[frame]
        out.update({f"{key}_ring": r, f"{key}_m": mode["m"],
                    f"{key}_sigma": p["amplitude"] / SIGMA,
                    f"{key}_stderr_sigma": p["stderr"] / SIGMA,
                    f"{key}_resolved": p["resolved"]})
        if frame == "lab":
            out["sector_lab_lifetime_s"] = lifetime(mode["lifetime_lab"])
    _, r, mode = best_sector(rings, 1, "lab", False)
    out.update(vtheta_lab_ring=r, vtheta_lab_m=mode["m"], vtheta_lab=mode["lab"]["amplitude"],
               vtheta_lab_stderr=mode["lab"]["stderr"], vtheta_lab_resolved=mode["lab"]["resolved"])
    cells = st["cells"]
    out["roll_cells"] = len(cells)
    if cells:
        out.update(roll_main_top_flows=cells[0]["top_flows"], roll_main_psi=cells[0]["peak"],
                   roll_main_psi_stderr=cells[0]["stderr"],
                   roll_main_rho_over_r=cells[0]["rho_over_r"],
                   roll_main_zeta_over_h=cells[0]["zeta_over_h"])
    if len(cells) > 1:
        c = cells[1]
        out.update(roll_second_top_flows=c["top_flows"], roll_second_strength=c["strength"],
                   roll_second_rho_over_r=c["rho_over_r"], roll_second_zeta_over_h=c["zeta_over_h"])
    out["psi_continuity"] = st["continuity"]
    out["psi_top_flux_sigmas"] = st["top_flux_sigmas"]
    drift = s.get("drift", {})
    sigmas = lambda d: d["change"] / d["stderr"] if d and d["stderr"] else ""
    out.update(steady=s.get("steady", ""), omega_t_drift_sigmas=sigmas(drift.get("omega_t")),
               omega_r_drift_sigmas=sigmas(drift.get("omega_r")),
               psi_net_flux=st.get("net_flux", ""), psi_net_flux_stderr=st.get("net_flux_stderr", ""),
               psi_net_flux_drift_sigmas=sigmas(drift.get("psi_net_flux")))
    return out


def fmt(x, digits=3):
    return "—" if x in ("", None) else f"{float(x):.{digits}f}"


def markdown(path):
    rows = list(csv.DictReader(open(path)))
    print("| depth | drive | α | state | ω_r (rad/s) | heap m=1, orbit frame (σ) | f/2 wave: m, f (Hz), A (σ) | free wave: m, f, A | beat line: m, f, A | carried: m, f, A | floor A (σ) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        wave = lambda k: "—" if not r[f"{k}_m"] else (
            f"{r[f'{k}_m']}, {float(r[f'{k}_hz']):+.1f}, {float(r[f'{k}_amplitude_sigma']):.3f}"
            f" ± {float(r[f'{k}_amplitude_stderr_sigma']):.3f}")
        print(f"| {r['depth']} | {r['drive']} | {float(r['alpha_deg']):.0f} | {r['state']} | "
              f"{float(r['omega_r']):+.3f} ± {float(r['omega_r_stderr']):.3f} | "
              f"{fmt(r['heap_m1_orbit_sigma'], 4)} ± {fmt(r['heap_m1_orbit_stderr_sigma'], 4)} | "
              f"{wave('half')} | {wave('free')} | {wave('beat')} | {wave('advected')} | "
              f"{fmt(r['amplitude_floor_sigma'], 4)} |")
    print()
    print("| depth | drive | α | lab sector: ring, m, amplitude (σ) | its lifetime (s) | orbit sector m ≥ 2: ring, m, amplitude (σ) | v_θ lab sector: m, amplitude (m/s) | roll cells | strongest: top flows, Ψ (1/s), ρ/R, ζ/H | second: top flows, strength, ρ/R, ζ/H | continuity, top flux (errors) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        res = lambda k: "" if r[k] == "True" else " (not resolved)"
        second = "—" if not r["roll_second_top_flows"] else (
            f"{r['roll_second_top_flows']}, {float(r['roll_second_strength']):.2f}, "
            f"{float(r['roll_second_rho_over_r']):.2f}, {float(r['roll_second_zeta_over_h']):.2f}")
        print(f"| {r['depth']} | {r['drive']} | {float(r['alpha_deg']):.0f} | "
              f"{r['sector_lab_ring']}, {r['sector_lab_m']}, {fmt(r['sector_lab_sigma'], 4)} ± "
              f"{fmt(r['sector_lab_stderr_sigma'], 4)}{res('sector_lab_resolved')} | "
              f"{r['sector_lab_lifetime_s'] or '—'} | "
              f"{r['sector_orbit_ring']}, {r['sector_orbit_m']}, {fmt(r['sector_orbit_sigma'], 4)} ± "
              f"{fmt(r['sector_orbit_stderr_sigma'], 4)}{res('sector_orbit_resolved')} | "
              f"{r['vtheta_lab_m']}, {fmt(r['vtheta_lab'], 5)} ± {fmt(r['vtheta_lab_stderr'], 5)}"
              f"{res('vtheta_lab_resolved')} | {r['roll_cells']} | "
              f"{r['roll_main_top_flows']}, {float(r['roll_main_psi']):+.0f} ± {float(r['roll_main_psi_stderr']):.0f}, "
              f"{float(r['roll_main_rho_over_r']):.2f}, {float(r['roll_main_zeta_over_h']):.2f} | "
              f"{second} | {fmt(r['psi_continuity'], 2)}, {fmt(r['psi_top_flux_sigmas'], 2)} |")


# The replicated runs' measures the page compares: (label, column, digits).
# (label, column, digits, the column of each run's own block error or None).
MEASURES = [
    ("ω_r (rad/s)", "omega_r", 3, "omega_r_stderr"),
    ("ω_t (rad/s)", "omega_t", 3, "omega_t_stderr"),
    ("heap m=1, orbit frame (σ)", "heap_m1_orbit_sigma", 4, "heap_m1_orbit_stderr_sigma"),
    ("f/2 wave A (σ)", "half_amplitude_sigma", 4, "half_amplitude_stderr_sigma"),
    ("main roll Ψ (1/s)", "roll_main_psi", 0, "roll_main_psi_stderr"),
    ("second roll's strength", "roll_second_strength", 3, None),
    ("Ψ's net flux (1/s)", "psi_net_flux", 1, "psi_net_flux_stderr"),
]


# The drifts summary.json judges, with the block error of the quantity each is of.
DRIFTS = [
    ("omega_t_drift_sigmas", "omega_t", "omega_t_stderr"),
    ("omega_r_drift_sigmas", "omega_r", "omega_r_stderr"),
    ("psi_net_flux_drift_sigmas", "psi_net_flux", "psi_net_flux_stderr"),
]


def values(runs, col):
    return [float(r[col]) for r in runs if r[col] not in ("", None)]


def variance(vals):
    m = sum(vals) / len(vals)
    return sum((v - m) ** 2 for v in vals) / (len(vals) - 1)


def pooled_sd(groups, col):
    """The replicas' standard deviation of `col`, pooled over the drives of one point
    (each drive's runs about their own mean): 2 degrees of freedom a drive."""
    num = den = 0
    for runs in groups:
        vals = values(runs, col)
        if len(vals) >= 2:
            num += variance(vals) * (len(vals) - 1)
            den += len(vals) - 1
    return math.sqrt(num / den) if den else float("nan")


def replica_markdown(path):
    rows = list(csv.DictReader(open(path)))
    groups = {}
    for r in rows:
        groups.setdefault((r["depth"], r["drive"]), []).append(r)
    points = {}
    for (depth, _), runs in groups.items():
        points.setdefault(depth, []).append(runs)
    # A measure's run-to-run sd: the replicas' spread pooled over the point's drives, but
    # never below the runs' own block errors (two or four degrees of freedom can tell a
    # spread far too small by chance).
    def spread(g, col, err):
        runs = [r for runs in g for r in runs]
        blocks = values(runs, err) if err else []
        block = math.sqrt(sum(b * b for b in blocks) / len(blocks)) if blocks else 0.0
        return max(pooled_sd(g, col), block)

    sd = {(d, col): spread(g, col, err) for d, g in points.items() for _, col, _, err in MEASURES}
    # The steady test calibrated by the point's replicas: each drift over its block error,
    # divided by the replicas' sd over the mean block error (never below 1: the strict
    # test is the floor).
    ratio = {}
    for d, g in points.items():
        for _, col, err in DRIFTS:
            runs = [r for runs in g for r in runs]
            blocks = values(runs, err)
            if blocks:
                block = math.sqrt(sum(b * b for b in blocks) / len(blocks))
                ratio[(d, col)] = max(1.0, pooled_sd(g, col) / block)
    stats = {}
    print("| point | drive | runs | steady: strict, calibrated | lab sectors resolved: height, v_θ | "
          + " | ".join(m[0] for m in MEASURES) + " |")
    print("|---|---|---|---|---|" + "---|" * len(MEASURES))
    for (depth, drive), runs in groups.items():
        cells = []
        for label, col, digits, _ in MEASURES:
            vals = values(runs, col)
            if not vals:
                cells.append("—")
                continue
            m, e = sum(vals) / len(vals), sd[(depth, col)] / math.sqrt(len(vals))
            stats[(depth, drive, col)] = (m, e)
            miss = "" if len(vals) == len(runs) else f" ({len(vals)} of {len(runs)})"
            cells.append(f"{m:+.{digits}f} ± {e:.{digits}f}{miss}")
        strict = sum(r["steady"] == "True" for r in runs)
        calibrated = sum(
            all(r[z] in ("", None) or abs(float(r[z])) <= 3 * ratio[(depth, col)] for z, col, _ in DRIFTS)
            for r in runs)
        sectors = ", ".join(str(sum(r[k] == "True" for r in runs))
                            for k in ("sector_lab_resolved", "vtheta_lab_resolved"))
        print(f"| {depth} | {drive} | {len(runs)} | {strict}, {calibrated} | {sectors} | "
              + " | ".join(cells) + " |")
    print()
    print("Calibration (replica sd over block error, pooled over the drives; at least 1): " + "; ".join(
        f"{d} {col} {ratio[(d, col)]:.2f}" for d in points for _, col, _ in DRIFTS if (d, col) in ratio))
    print()
    print("Each beating drive against the pure one (difference over the combined errors):")
    print()
    print("| point | drive | " + " | ".join(m[0] for m in MEASURES) + " |")
    print("|---|---|" + "---|" * len(MEASURES))
    for (depth, drive) in groups:
        if drive == "pure":
            continue
        cells = []
        for _, col, _, _ in MEASURES:
            a, b = stats.get((depth, drive, col)), stats.get((depth, "pure", col))
            cells.append("—" if not a or not b else f"{(a[0] - b[0]) / math.hypot(a[1], b[1]):+.1f}")
        print(f"| {depth} | {drive} | " + " | ".join(cells) + " |")


def replicas(top):
    w = csv.DictWriter(sys.stdout, REPLICA_COLUMNS, lineterminator="\n")
    w.writeheader()
    for depth in ("paper", "lab"):
        for drive in DRIVES:
            points = os.path.join(top, f"{depth}-{drive}", "points")
            if not os.path.isdir(points):
                continue
            for name in sorted(os.listdir(points)):
                if not os.path.isfile(os.path.join(points, name, "summary.json")):
                    continue
                r = row(os.path.join(points, name), depth, drive)
                r["replica"] = int(name.split("_r")[1]) if "_r" in name else 0
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--markdown":
        return markdown(sys.argv[2])
    if len(sys.argv) == 3 and sys.argv[1] == "--replicas":
        return replicas(sys.argv[2])
    if len(sys.argv) == 3 and sys.argv[1] == "--replica-markdown":
        return replica_markdown(sys.argv[2])
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    top = sys.argv[1]
    w = csv.DictWriter(sys.stdout, COLUMNS, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for depth in DEPTHS:
        for drive in DRIVES:
            points = os.path.join(top, f"{depth}-{drive}", "points")
            if not os.path.isdir(points):
                continue
            for name in sorted(os.listdir(points)):
                r = row(os.path.join(points, name), depth, drive)
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    if len(sys.argv) == 3:
        r = row(sys.argv[2], "paper", "pure")
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


if __name__ == "__main__":
    main()
