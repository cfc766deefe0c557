#!/usr/bin/env bash
# The gate of issue 30: what an event costs when the serial loop is cut into sectors with
# calendars of their own over one shared store (`engine.sectors = k`, one thread),
# against the serial loop, on the same start and the same events.
#   1. callgrind: instructions per event, from two runs of each side that differ only in
#      their event budget (E1 and E2), so that the set-up cancels;
#   2. wall clock: ROUNDS rounds, each alternating the serial loop and the zones, and the
#      ratio of their loop times (wall time less the set-up, measured as the wall time
#      of a run of 1 event).
# Writes target/zones/zones.csv; perf/zones.md quotes it.
#   usage: perf/zones.sh [BINARY] [ROUNDS] [N] [SECTORS]   (from the repository root)
set -euo pipefail
bin=$(realpath "${1:-target/ci/panflow}")
rounds=${2:-5}
n=${3:-256000}
k=${4:-2}
work=target/zones
mkdir -p "$work"
box=(configs/box.toml --set init.kind=fcc --set run.equilibrate=1e9 --set particles.n="$n"
     --set box.packing_fraction=0.45)
serial=(--set engine.sectors=1)
zones=(--set engine.sectors="$k" --set engine.threads=1)
field() { python3 -c "import json,sys;d=json.load(open(sys.argv[1]));print(eval(sys.argv[2]))" "$1" "$2"; }
run() { # out, events, args...
  local out=$1 e=$2; shift 2
  rm -rf "$out"; "$bin" run "${box[@]}" --set run.max_events="$e" "$@" --out "$out" -q >/dev/null
}
instructions() { # events, args...
  local e=$1; shift
  local f="$work/callgrind-$e-${*: -1}.out"
  valgrind --tool=callgrind --callgrind-out-file="$f" "$bin" run "${box[@]}" \
      --set run.max_events="$e" "$@" --out "$work/cg" -q >/dev/null 2>&1
  awk '/^summary:|^totals:/ {print $2; exit}' "$f"
}
if [ "${SKIP_CALLGRIND:-0}" != 1 ]; then
  e1=${E1:-1000000}; e2=${E2:-2000000}
  s1=$(instructions "$e1" "${serial[@]}"); s2=$(instructions "$e2" "${serial[@]}")
  z1=$(instructions "$e1" "${zones[@]}"); z2=$(instructions "$e2" "${zones[@]}")
  python3 - "$s1" "$s2" "$z1" "$z2" "$e1" "$e2" <<'PY' | tee "$work/callgrind.txt"
import sys
s1, s2, z1, z2, e1, e2 = map(int, sys.argv[1:])
s, z = (s2 - s1) / (e2 - e1), (z2 - z1) / (e2 - e1)
print(f"instructions per event, events {e1}-{e2}: serial {s:.0f}, zones {z:.0f}, ratio {z / s:.4f}")
PY
fi
csv=$work/zones.csv
echo "round,serial_wall,zones_wall,serial_setup,zones_setup,ratio,same_hash,border_fraction,events_per_superstep,late" > "$csv"
events=${EVENTS:-8000000}
for r in $(seq 1 "$rounds"); do
  run "$work/s1" 1 "${serial[@]}"; ss=$(field "$work/s1/summary.json" "d['wall_seconds']")
  run "$work/s" "$events" "${serial[@]}"; sw=$(field "$work/s/summary.json" "d['wall_seconds']")
  run "$work/z1" 1 "${zones[@]}"; zs=$(field "$work/z1/summary.json" "d['wall_seconds']")
  run "$work/z" "$events" "${zones[@]}"; zw=$(field "$work/z/summary.json" "d['wall_seconds']")
  same=$(python3 -c "import json;a=json.load(open('$work/s/summary.json'));b=json.load(open('$work/z/summary.json'));print(int(a['final_state_hash']==b['final_state_hash'] and a['events']==b['events'] and a['collisions']==b['collisions']))")
  z=$(field "$work/z/summary.json" "','.join(str(d['sector_engine'][k]) for k in ['border_fraction','events_per_superstep','late_border_events'])")
  ratio=$(python3 -c "print(($zw - $zs) / ($sw - $ss))")
  echo "$r,$sw,$zw,$ss,$zs,$ratio,$same,$z" | tee -a "$csv"
done
[ "$rounds" -gt 0 ] && python3 -c "
import csv,statistics
rows=list(csv.DictReader(open('$csv')))
print('median loop-time ratio zones/serial:', statistics.median(float(r['ratio']) for r in rows))"
