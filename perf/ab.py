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
          (kept; without it a temporary folder, removed at the end)
example (from the repository root):
  perf/ab.py 8 collisions_per_cpu_second /tmp/old target/release/panflow -- \\
      run configs/box.toml --set init.kind=file --set init.file=START \\
      --set run.equilibrate=0 --set run.duration=2
"""
import contextlib
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time


def run_sliced(cmds, slice_s=0.02, core="0", stdouts=None, cwds=None):
    """Run the commands on one core, taking turns in slices of `slice_s` seconds.
    Returns (exit status, CPU seconds of user and system time) per command, from the
    kernel's accounting of each child (wait4). `stdouts`: a file path per command
    (else discarded); `cwds`: a working directory per command."""
    procs = []
    for k, cmd in enumerate(cmds):
        out = open(stdouts[k], "w") if stdouts else subprocess.DEVNULL
        p = subprocess.Popen(
            ["taskset", "-c", core] + cmd,
            stdout=out,
            stderr=subprocess.DEVNULL,
            cwd=cwds[k] if cwds else None,
        )
        os.kill(p.pid, signal.SIGSTOP)
        procs.append(p)
    done = {}
    while len(done) < len(procs):
        for p in procs:
            if p.pid in done:
                continue
            os.kill(p.pid, signal.SIGCONT)
            time.sleep(slice_s)
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid == 0:
                os.kill(p.pid, signal.SIGSTOP)
            else:
                done[p.pid] = (os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime)
    return [done[p.pid] for p in procs]


@contextlib.contextmanager
def scratch(prefix):
    """The runs' folder: `WORK` from the environment, kept for inspection; else a fresh
    temporary folder, removed when the measurement ends (or fails)."""
    if "WORK" in os.environ:
        work = os.path.abspath(os.environ["WORK"])
        os.makedirs(work, exist_ok=True)
        yield work
        return
    work = tempfile.mkdtemp(prefix=prefix)
    try:
        yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main():
    with scratch("panflow-ab-") as work:
        measure(work)


def measure(work):
    if "--" not in sys.argv or len(sys.argv) < 6:
        sys.exit(__doc__)
    rounds, metric, bin_a, bin_b = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
    shared = sys.argv[sys.argv.index("--") + 1 :]
    slice_s = float(os.environ.get("SLICE", "0.02"))
    core = os.environ.get("CORE", "0")
    sides = {
        "a": (bin_a, os.environ.get("A_ARGS", "").split()),
        "b": (bin_b, os.environ.get("B_ARGS", "").split()),
    }
    rates = {"a": [], "b": []}
    ratios = []
    for r in range(rounds):
        # Alternate who starts, so neither side always gets the first slice.
        order = ("a", "b") if r % 2 == 0 else ("b", "a")
        cmds = []
        for tag in order:
            binary, extra = sides[tag]
            cmds.append([binary] + shared + extra + ["--out", f"{work}/{tag}"])
        for cmd, (status, _) in zip(cmds, run_sliced(cmds, slice_s, core)):
            if status != 0:
                sys.exit(f"a run failed: {' '.join(cmd)}")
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
