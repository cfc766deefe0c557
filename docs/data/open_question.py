#!/usr/bin/env python3
"""Gather issue 24's controlled runs (docs/data/open_question.sh) into one table.

usage: docs/data/open_question.py OUT [PAPER] > docs/data/open_question.csv
       docs/data/open_question.py --markdown docs/data/open_question.csv   # the page's tables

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


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--markdown":
        return markdown(sys.argv[2])
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    top = sys.argv[1]
    w = csv.DictWriter(sys.stdout, COLUMNS, lineterminator="\n")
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
