#!/usr/bin/env python3
"""panflow against Smallenburg's EDMD (the fastest published hard-sphere EDMD code;
F. Smallenburg, Eur. Phys. J. E 45, 22 (2022), public repository FSmallenburg/EDMD):
collisions per CPU-second of the periodic elastic box, both codes from the same
positions (a fluid), over a span of simulated time so that set-up and output cancel.

The peer is its `Single` program (neighbour lists, one event per particle), built with
its own Makefile's flags (gcc -Ofast -funroll-loops -march=native). Its parameters are
globals at the top of mdSingle.c; the copy built here sets the run's end time, reads
the start from init.sph and turns its thermostat off (its default is on: rescaling
events a panflow box does not have).

Each round runs the two codes side by side on one core in slices (perf/ab.py's
`run_sliced`: whatever else loads the machine loads both alike), first over T1 and then
over T2 of simulated time from the same start; a code's rate is

    (collisions(T2) - collisions(T1)) / (CPU(T2) - CPU(T1)),

the CPU seconds being the kernel's account of each process, and the round's ratio is
panflow's rate over the peer's. With `--ours K` panflow's runs go to K·T1 and K·T2
instead: at K near the ratio both runs of a pair end together, so that neither spends
its last part alone on the core (a code that finishes first leaves the other the core
and the caches to itself, and the machine's state then weighs on one code only). The start is panflow's own: a Lubachevsky-Stillinger
compression to eta (the box's `init.kind = "random"`), equilibrated for `--equilibrate`
time units (or --start FILE, a panflow final_state.xyz), written in the peer's .sph
format (`a x y z radius` per sphere); the peer draws its own velocities at kT = 1. Not
an FCC lattice: at eta = 0.50 (inside coexistence) it stays a crystal, with fewer
collisions per unit time than the fluid the benchmark is about.

usage: perf/peer.py PEER_CHECKOUT [--bin target/release/panflow] [--n 32000] [--eta 0.5]
                    [--t1 2] [--t2 10] [--rounds 5] [--equilibrate 2] [--start FILE]
                    [--ours K]
  PEER_CHECKOUT  a checkout of https://github.com/FSmallenburg/EDMD
  env  WORK: scratch (kept; without it a temporary folder, removed at the end);
       SLICE, CORE as in perf/ab.py
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ab import run_sliced, scratch  # noqa: E402


def build_peer(checkout, work, t_end):
    """The peer's Single program, ending at `t_end`, reading init.sph, no thermostat."""
    src = os.path.join(checkout, "Single")
    out = os.path.join(work, f"peer-src-{t_end:g}")
    os.makedirs(out, exist_ok=True)
    for f in ("mdSingle.c", "mdSingle.h", "mt19937ar.c"):
        shutil.copy(os.path.join(src, f), out)
    path = os.path.join(out, "mdSingle.c")
    code = open(path).read()
    for pattern, value in [
        (r"double maxtime = [^;]*;", f"double maxtime = {t_end!r};"),
        (r"int initialconfig = [^;]*;", "int initialconfig = 0;"),
        (r'char inputfilename\[100\] = "[^"]*";', 'char inputfilename[100] = "init.sph";'),
        (r"int makesnapshots = [^;]*;", "int makesnapshots = 0;"),
        (r"const int usethermostat = [^;]*;", "const int usethermostat = 0;"),
    ]:
        code, hits = re.subn(pattern, value, code)
        if hits != 1:
            sys.exit(f"the peer's source has changed: no single match for {pattern}")
    open(path, "w").write(code)
    binary = os.path.join(work, f"peer-{t_end:g}")
    subprocess.run(
        ["gcc", "-Wall", "-Ofast", "-funroll-loops", "-march=native", path, "-o", binary, "-lm"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return binary


def to_sph(xyz, sph):
    """panflow's extended XYZ (periodic box) in the peer's .sph format."""
    lines = open(xyz).read().splitlines()
    n = int(lines[0])
    lattice = [float(x) for x in re.search(r'Lattice="([^"]*)"', lines[1]).group(1).split()]
    sizes = (lattice[0], lattice[4], lattice[8])
    props = re.search(r"Properties=(\S+)", lines[1]).group(1).split(":")
    columns, k = {}, 0
    for name, _, width in zip(props[0::3], props[1::3], props[2::3]):
        columns[name] = k
        k += int(width)
    pos, radius = columns["pos"], columns["radius"]
    with open(sph, "w") as f:
        f.write(f"{n}\n{sizes[0]:.17g} {sizes[1]:.17g} {sizes[2]:.17g}\n")
        for line in lines[2 : 2 + n]:
            c = line.split()
            x, y, z = (float(c[pos + a]) for a in range(3))
            f.write(f"a {x:.17g}  {y:.17g}  {z:.17g}  {float(c[radius]):.17g}\n")


def peer_collisions(stdout, t_end):
    """The collision count of the peer's last report, at `t_end`."""
    reports = re.findall(r"Simtime: ([0-9.]+), Collisions: (\d+)", open(stdout).read())
    if not reports or abs(float(reports[-1][0]) - t_end) > 1e-6:
        sys.exit(f"the peer did not report at t = {t_end}: see {stdout}")
    return int(reports[-1][1])


def main():
    ap = argparse.ArgumentParser(usage=__doc__)
    ap.add_argument("checkout")
    ap.add_argument("--bin", default="target/release/panflow")
    ap.add_argument("--n", type=int, default=32000)
    ap.add_argument("--eta", type=float, default=0.5)
    ap.add_argument("--t1", type=float, default=2.0)
    ap.add_argument("--t2", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--equilibrate", type=float, default=2.0)
    ap.add_argument("--start")
    ap.add_argument("--ours", type=float, default=1.0)
    a = ap.parse_args()
    for t in (a.t1, a.t2):
        if t != int(t):
            sys.exit("--t1 and --t2 must be whole time units (the peer reports once per unit)")
    with scratch("panflow-peer-") as work:
        compare(a, work)


def compare(a, work):
    slice_s = float(os.environ.get("SLICE", "0.02"))
    core = os.environ.get("CORE", "0")
    panflow = os.path.abspath(a.bin)
    box = ["run", os.path.abspath("configs/box.toml"), "--set", f"particles.n={a.n}",
           "--set", f"box.packing_fraction={a.eta}"]
    start = a.start
    if start is None:
        subprocess.run(
            [panflow] + box + ["--set", "init.kind=random", "--set", f"run.equilibrate={a.equilibrate}",
                               "--set", "run.duration=0.1", "--out", f"{work}/start", "-q"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        start = f"{work}/start/final_state.xyz"
    start = os.path.abspath(start)
    peers = {t: build_peer(a.checkout, work, t) for t in (a.t1, a.t2)}
    ratios, rates = [], {"panflow": [], "peer": []}
    for r in range(a.rounds):
        got = {}
        for t in (a.t1, a.t2):
            peer_dir = f"{work}/peer-run-{t:g}"
            os.makedirs(peer_dir, exist_ok=True)
            to_sph(start, f"{peer_dir}/init.sph")
            ours = [panflow] + box + ["--set", "init.kind=file", "--set", f"init.file={start}",
                                      "--set", "run.equilibrate=0",
                                      "--set", f"run.duration={a.ours * t}",
                                      "--out", f"{work}/panflow-{t:g}", "-q"]
            cmds = [ours, [peers[t]]]
            cwds = [work, peer_dir]
            stdouts = [f"{work}/panflow-{t:g}.log", f"{peer_dir}/stdout"]
            if r % 2:
                cmds, cwds, stdouts = cmds[::-1], cwds[::-1], stdouts[::-1]
            result = dict(zip([c[0] for c in cmds], run_sliced(cmds, slice_s, core, stdouts, cwds)))
            for cmd, (status, _) in result.items():
                if status != 0:
                    sys.exit(f"a run failed: {cmd}")
            summary = json.load(open(f"{work}/panflow-{t:g}/summary.json"))
            got[t] = {
                "panflow": (summary["pair_collisions"], result[panflow][1]),
                "peer": (peer_collisions(f"{peer_dir}/stdout", t), result[peers[t]][1]),
            }
        rate = {}
        for code in ("panflow", "peer"):
            (c1, s1), (c2, s2) = got[a.t1][code], got[a.t2][code]
            rate[code] = (c2 - c1) / (s2 - s1)
            rates[code].append(rate[code])
        ratios.append(rate["panflow"] / rate["peer"])
        print(
            f"round {r + 1}: panflow {rate['panflow'] / 1e6:.3f} M  peer {rate['peer'] / 1e6:.3f} M"
            f"  collisions per CPU-second, ratio {ratios[-1]:.3f}",
            flush=True,
        )
    med = statistics.median
    print(
        f"N = {a.n}, eta = {a.eta}, span t = {a.t1:g}..{a.t2:g} (panflow {a.ours * a.t1:g}..{a.ours * a.t2:g}): panflow {med(rates['panflow']) / 1e6:.3f} M, "
        f"peer {med(rates['peer']) / 1e6:.3f} M collisions per CPU-second; ratio median "
        f"{med(ratios):.3f} (min {min(ratios):.3f}, max {max(ratios):.3f}, n = {a.rounds})"
    )


if __name__ == "__main__":
    main()
