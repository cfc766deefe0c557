#!/usr/bin/env bash
# The 10⁹-event campaign (issue 6): the paper's pan (N = 2175, α = 144°) at f = 5 … 55 Hz,
# EVENTS events per point, each run to its event budget with zero escapes and no overlap
# beyond tolerance (the run fails loudly otherwise). Prints a markdown table.
#   usage: perf/campaign.sh [BINARY] [EVENTS]   (from the repository root)
set -uo pipefail
bin=${1:-target/release/panflow}
events=${2:-100000000}
work=${WORK:-target/panflow-campaign}
mkdir -p "$work"
echo "| f (Hz) | events | simulated time (s) | CPU (s) | largest overlap (σ) | escapes | outcome |"
echo "|---|---|---|---|---|---|---|"
for f in 5 10 15 20 25.5 30 35 40 45 50 55; do
  d="$work/f$f"
  # Long enough that the event budget, not the clock, ends each run.
  if "$bin" run --set forcing.frequency_hz=$f --set run.equilibrate=1000 --set run.duration=1000 \
      --set run.max_events=$events --out "$d" > "$d.log" 2>&1; then
    python3 - "$f" "$d" <<'PY'
import json, sys
f, d = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
print(f'| {f} | {s["events"]:,} | {s["sim_time"]:.2f} | {s["cpu_seconds"]:.0f} | {s["overlap_max"]:.1e} | {s["escapes"]} | finished |')
PY
  else
    echo "| $f | — | — | — | — | — | stopped: $(grep -iE 'error|overlap|runaway|escape' "$d.log" | head -1 | tr '|' '/') |"
  fi
done
