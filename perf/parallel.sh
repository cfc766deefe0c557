#!/usr/bin/env bash
# The sector path's speed (issue 16), one sitting: for each workload, the serial path,
# the sector path on 1 and 2 threads (wall clock, the same start and events,
# interleaved over ROUNDS rounds), and the machine's limit: two serial runs side by
# side against one alone. Writes perf/parallel.csv.
#   usage: perf/parallel.sh [BINARY] [ROUNDS]   (from the repository root)
set -euo pipefail
bin=$(realpath "${1:-target/ci/panflow}")
rounds=${2:-3}
work=target/parallel
mkdir -p "$work"
csv=perf/parallel.csv
echo "workload,n,events,round,serial_wall,sectors1_wall,sectors2_wall,alone_wall,pair_wall_a,pair_wall_b,committed_fraction,cross_sector_fraction" > "$csv"
field() { python3 -c "import json,sys;d=json.load(open(sys.argv[1]));print(eval(sys.argv[2]))" "$1" "$2"; }
run() { # out, args...
  local out=$1; shift
  rm -rf "$out"; "$bin" run "$@" --out "$out" -q >/dev/null
  field "$out/summary.json" "d['wall_seconds']"
}
workload() { # name, events, args...
  local name=$1 events=$2; shift 2
  local args=("$@" --set run.max_events="$events" --set run.equilibrate=1e9)
  for r in $(seq 1 "$rounds"); do
    local s=$(run "$work/$name-s" "${args[@]}" --set engine.sectors=1)
    local a=$(run "$work/$name-1" "${args[@]}" --set engine.sectors=4 --set engine.threads=1)
    local b=$(run "$work/$name-2" "${args[@]}" --set engine.sectors=4 --set engine.threads=2)
    local cf=$(field "$work/$name-2/summary.json" "d['sector_path']['committed']/d['sector_path']['speculated']")
    local xf=$(field "$work/$name-2/summary.json" "d['sector_path']['cross_sector']/d['events']")
    local n=$(field "$work/$name-s/summary.json" "d['n']")
    # The limit: one serial run alone, then two side by side.
    local alone=$(run "$work/$name-alone" "${args[@]}" --set engine.sectors=1)
    rm -rf "$work/$name-pa" "$work/$name-pb"
    "$bin" run "${args[@]}" --set engine.sectors=1 --out "$work/$name-pa" -q >/dev/null &
    "$bin" run "${args[@]}" --set engine.sectors=1 --out "$work/$name-pb" -q >/dev/null
    wait
    local pa=$(field "$work/$name-pa/summary.json" "d['wall_seconds']")
    local pb=$(field "$work/$name-pb/summary.json" "d['wall_seconds']")
    echo "$name,$n,$events,$r,$s,$a,$b,$alone,$pa,$pb,$cf,$xf" | tee -a "$csv"
  done
}
box=(configs/box.toml --set init.kind=fcc)
workload box-32000-eta0.50 3000000 "${box[@]}" --set particles.n=32000 --set box.packing_fraction=0.50
workload box-256000-eta0.45 3000000 "${box[@]}" --set particles.n=256000 --set box.packing_fraction=0.45
workload pan-15000 2000000 configs/large.toml
for n in 10000 100000 1000000; do
  workload box-$n-eta0.50 3000000 "${box[@]}" --set particles.n=$n --set box.packing_fraction=0.50
done
