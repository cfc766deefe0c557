#!/usr/bin/env python3
"""A/B speed of two panflow binaries (or two settings) under the same machine load.

The machine is shared: separate runs of one binary differ by 10-25%, which hides the
few per cent an engine change is worth. Here both runs live on one core at once and
take turns in short slices (SIGSTOP/SIGCONT, 20 ms by default), so whatever else loads
the machine loads both alike; each run's rate comes from its own summary.json (CPU
seconds), and the ratio B/A of each round is the measurement. An A/A test on this
machine gave ratios 0.998-1.042 over 6 rounds, against 0.81-1.22 for separate runs.

usage: perf/ab.py ROUNDS METRIC BIN_A BIN_B -- ARGS...
  METRIC  a summary.json field, e.g. collisions_per_cpu_second, events_per_cpu_second
  ARGS    the panflow arguments both share (`--out` is added)
  env     A_ARGS / B_ARGS: extra arguments for one side (A/B of a setting);
          SLICE: seconds per turn (0.02); CORE: the core both run on (0); WORK: scratch
example (from the repository root):
  perf/ab.py 8 collisions_per_cpu_second /tmp/old target/release/panflow -- \\
      run configs/box.toml --set init.kind=file --set init.file=START \\
      --set run.equilibrate=0 --set run.duration=2
"""
import json
import os
import signal
import statistics
import subprocess
import sys
import time


def main():
    if "--" not in sys.argv or len(sys.argv) < 6:
        sys.exit(__doc__)
    rounds, metric, bin_a, bin_b = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
    shared = sys.argv[sys.argv.index("--") + 1 :]
    slice_s = float(os.environ.get("SLICE", "0.02"))
    core = os.environ.get("CORE", "0")
    work = os.environ.get("WORK", "/tmp/panflow-ab")
    sides = {
        "a": (bin_a, os.environ.get("A_ARGS", "").split()),
        "b": (bin_b, os.environ.get("B_ARGS", "").split()),
    }
    rates = {"a": [], "b": []}
    ratios = []
    for r in range(rounds):
        procs = []
        # Alternate who starts, so neither side always gets the first slice.
        for tag in ("a", "b") if r % 2 == 0 else ("b", "a"):
            binary, extra = sides[tag]
            cmd = ["taskset", "-c", core, binary] + shared + extra + ["--out", f"{work}/{tag}"]
            p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            os.kill(p.pid, signal.SIGSTOP)
            procs.append(p)
        live = list(procs)
        while live:
            for p in list(live):
                os.kill(p.pid, signal.SIGCONT)
                time.sleep(slice_s)
                if p.poll() is None:
                    os.kill(p.pid, signal.SIGSTOP)
                else:
                    live.remove(p)
        for p in procs:
            if p.wait() != 0:
                sys.exit(f"a run failed: {' '.join(p.args)}")
        got = {t: json.load(open(f"{work}/{t}/summary.json"))[metric] for t in ("a", "b")}
        for t in got:
            rates[t].append(got[t])
        ratios.append(got["b"] / got["a"])
        print(f"round {r + 1}: A {got['a']:.4g}  B {got['b']:.4g}  B/A {ratios[-1]:.3f}", flush=True)
    med = statistics.median
    print(
        f"A median {med(rates['a']):.4g}  B median {med(rates['b']):.4g}  "
        f"B/A median {med(ratios):.3f} (min {min(ratios):.3f}, max {max(ratios):.3f}, n = {rounds})"
    )


if __name__ == "__main__":
    main()
