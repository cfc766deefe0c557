#!/usr/bin/env python3
"""A run from Python against the same run from the CLI, alternately, in one sitting.

    python perf/python_speed.py CLI [ROUNDS]     # with the panflow package importable

Each round runs the default point with `CLI run --out D -q` and with
`panflow.run(progress=False)`, checks that both hashes agree, and prints both runs'
events per CPU-second (the run thread's CPU time) and their ratio; then the median.
"""
import json
import statistics
import subprocess
import sys
import tempfile
import time

import panflow


def main():
    cli = sys.argv[1]
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 6
    ratios = []
    for k in range(rounds):
        d = tempfile.mkdtemp(prefix="panflow-speed-")
        t0 = time.perf_counter()
        subprocess.run([cli, "run", "--out", d, "-q"], check=True, capture_output=True)
        wall_cli = time.perf_counter() - t0
        s = json.load(open(f"{d}/summary.json"))
        t0 = time.perf_counter()
        r = panflow.run(progress=False)
        wall_py = time.perf_counter() - t0
        assert r.final_state_hash == s["final_state_hash"], "the hashes differ"
        a, b = s["events_per_cpu_second"], r.summary["events_per_cpu_second"]
        ratios.append(b / a)
        print(f"round {k + 1}: CLI {a / 1e6:.3f} M ev/CPU-s ({wall_cli:.2f} s), "
              f"Python {b / 1e6:.3f} ({wall_py:.2f} s), Python/CLI {b / a:.3f}")
    print(f"median Python/CLI {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f}, n = {rounds})")


if __name__ == "__main__":
    main()
