#!/usr/bin/env bash
# The sector engine's speed (issues 21, 30), one sitting: for each workload, the serial
# loop, the sector engine on 1 and on 2 threads (wall clock, the same start and events,
# alternated over ROUNDS rounds), and the machine's limit: two serial runs side by side
# against one alone. Each row also carries the sector engine's own counts (2 threads):
# border fraction, events per superstep, late entries, violations, waits, parked waits,
# parallel phases and border pieces, and whether the hash is the serial loop's. Spans:
# LAB_SPAN and LARGE_SPAN (run.equilibrate and run.duration of the laboratory and the
# large pan). Writes target/parallel/zones.csv; copying it over perf/zones_threads.csv
# is a deliberate step. (Issue 21's optimistic engine, measured by this script's
# earlier form into perf/parallel.csv, was removed in issue 30.)
#   usage: perf/parallel.sh [BINARY] [ROUNDS] [ONLY]   (from the repository root)
set -euo pipefail
bin=$(realpath "${1:-target/ci/panflow}")
rounds=${2:-3}
only=${3:-}
work=target/parallel
mkdir -p "$work"
csv=$work/zones.csv
engine="sector_engine"
fields="border_fraction events_per_superstep late_border_events late_interior_events violations waits parked_waits parallel_phases border_pieces"
header="border_fraction,events_per_superstep,late_border_events,late_interior_events,violations,waits,parked_waits,parallel_phases,border_pieces"
[ -n "$only" ] || echo "workload,n,events,sectors,round,serial_wall,sectors1_wall,sectors2_wall,alone_wall,pair_wall_a,pair_wall_b,same_hash,$header" > "$csv"
field() { python3 -c "import json,sys;d=json.load(open(sys.argv[1]));print(eval(sys.argv[2]))" "$1" "$2"; }
run() { # out, args...
  local out=$1; shift
  rm -rf "$out"; "$bin" run "$@" --out "$out" -q >/dev/null
  field "$out/summary.json" "d['wall_seconds']"
}
workload() { # name, sectors, args...
  local name=$1 k=$2; shift 2
  [ -z "$only" ] || [[ "$name" == *"$only"* ]] || return 0
  local args=("$@")
  for r in $(seq 1 "$rounds"); do
    local s=$(run "$work/$name-s" "${args[@]}" --set engine.sectors=1)
    local b=$(run "$work/$name-2" "${args[@]}" --set engine.sectors="$k" --set engine.threads=2)
    local a=$(run "$work/$name-1" "${args[@]}" --set engine.sectors="$k" --set engine.threads=1)
    local d="$work/$name-2/summary.json"
    local same=$(python3 -c "import json;a=json.load(open('$work/$name-s/summary.json'));b=json.load(open('$d'));c=json.load(open('$work/$name-1/summary.json'));print(int(a['final_state_hash']==b['final_state_hash']==c['final_state_hash'] and a['events']==b['events']))")
    local counts=$(field "$d" "','.join(str(d['$engine'][k]) for k in '$fields'.split())")
    local n=$(field "$work/$name-s/summary.json" "d['n']")
    local events=$(field "$work/$name-s/summary.json" "d['events']")
    # The limit: one serial run alone, then two side by side.
    local alone=$(run "$work/$name-alone" "${args[@]}" --set engine.sectors=1)
    rm -rf "$work/$name-pa" "$work/$name-pb"
    "$bin" run "${args[@]}" --set engine.sectors=1 --out "$work/$name-pa" -q >/dev/null &
    "$bin" run "${args[@]}" --set engine.sectors=1 --out "$work/$name-pb" -q >/dev/null
    wait
    local pa=$(field "$work/$name-pa/summary.json" "d['wall_seconds']")
    local pb=$(field "$work/$name-pb/summary.json" "d['wall_seconds']")
    echo "$name,$n,$events,$k,$r,$s,$a,$b,$alone,$pa,$pb,$same,$counts" | tee -a "$csv"
  done
}
box=(configs/box.toml --set init.kind=fcc --set run.equilibrate=1e9)
workload box-256000-eta0.45 2 "${box[@]}" --set particles.n=256000 --set box.packing_fraction=0.45 --set run.max_events=4000000
workload box-1000000-eta0.45 2 "${box[@]}" --set particles.n=1000000 --set box.packing_fraction=0.45 --set run.max_events=4000000
workload box-32000-eta0.50 2 "${box[@]}" --set particles.n=32000 --set box.packing_fraction=0.50 --set run.max_events=2000000
lab=(${LAB_SPAN:-0.05 0.01}); large=(${LARGE_SPAN:-0.1 0.1})
workload pan-experiment 2 configs/experiment.toml --set run.equilibrate="${lab[0]}" --set run.duration="${lab[1]}"
workload pan-large 2 configs/large.toml --set run.equilibrate="${large[0]}" --set run.duration="${large[1]}"
