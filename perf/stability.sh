#!/usr/bin/env bash
# Stress scenes (issue 6): each runs to completion with zero escapes and no overlap beyond
# tolerance, or ends with its diagnosis. Prints a markdown table (perf/stability.md).
#   usage: perf/stability.sh [BINARY] [SECONDS]   (from the repository root)
set -uo pipefail
bin=${1:-target/release/panflow}
secs=${2:-0.5}
work=${WORK:-target/panflow-stability}
mkdir -p "$work"
echo "| scene | settings | events | simulated time | largest overlap (σ) | escapes | outcome |"
echo "|---|---|---|---|---|---|---|"
scene() { # name, then run arguments
  local name=$1; shift
  local d="$work/$name"
  if "$bin" run "$@" --out "$d" > "$d.log" 2>&1; then
    python3 - "$name" "$d" "$*" <<'PY'
import json, sys
name, d, args = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
out = s.get("state", "finished")
print(f'| {name} | `{args}` | {s["events"]:,} | {s["sim_time"]:.3f} | {s["overlap_max"]:.1e} | {s.get("escapes", 0)} | {out} |')
PY
  else
    echo "| $name | \`$*\` | — | — | — | — | stopped: $(grep -v '^ ' "$d.log" | grep -iE 'error|overlap|runaway|escape' | head -1 | tr '|' '/') |"
  fi
}
run=(--set run.equilibrate=$secs --set run.duration=$secs)
scene heap-5Hz "${run[@]}" --set forcing.frequency_hz=5
scene gas-55Hz-lid "${run[@]}" --set forcing.frequency_hz=55 --set pan.lid_height=0.115
scene dense-bed-N4000 "${run[@]}" --set particles.n=4000
scene flat-gamma0 "${run[@]}" --set pan.tilt_deg=0
scene no-orbit "${run[@]}" --set pan.orbit_over_sigma=0
scene at-rest-f0 "${run[@]}" --set forcing.frequency_hz=0
scene fast-200Hz "${run[@]}" --set forcing.frequency_hz=200
scene box-e0.5-noTC configs/box.toml --set particles.n=500 --set box.packing_fraction=0.3 \
  --set collisions.restitution=0.5 --set collisions.tc_time=0 --set run.equilibrate=5 --set run.duration=5
scene box-e0.5-TC configs/box.toml --set particles.n=500 --set box.packing_fraction=0.3 \
  --set collisions.restitution=0.5 --set collisions.tc_time=1e-3 --set run.equilibrate=5 --set run.duration=5
