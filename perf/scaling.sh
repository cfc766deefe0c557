#!/usr/bin/env bash
# Cost per event against N (issue 5): the elastic box at eta = 0.30 for N = 1e3 ... 1e6
# (starts: an FCC lattice melted for 2 τ) and pans of growing radius at the paper's depth
# (N ∝ R²), lazy and reference engines from the same start. Lazy: a steady run of 20
# events per particle; reference: the same start for a fixed number of events (its cost
# per event is N times an advance). Writes $WORK/scaling.csv (target/panflow-scaling) and
# draws $WORK/figures/scaling.{png,svg}; copying them over perf/scaling.* is a deliberate
# step (`panflow figures perf --out target/perf-figures` redraws the tracked table).
#   usage: perf/scaling.sh [BINARY]   (from the repository root; about 5 minutes)
set -euo pipefail
bin=${1:-target/release/panflow}
work=${WORK:-target/panflow-scaling}
mkdir -p "$work"
[ -x "$bin" ] || cargo build --release
out=$work/scaling.csv
echo "system,n,engine,events,cpu_seconds,ns_per_event,engine_bytes,bytes_per_particle" > "$out"
row() { # system n engine dir
  python3 - "$@" >> "$out" <<'PY'
import json, sys
system, n, engine, d = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
ns = 1e9 * s["cpu_seconds"] / s["events"]
print(f'{system},{s["n"]},{engine},{s["events"]},{s["cpu_seconds"]:.4f},{ns:.1f},{s["engine_bytes"]},{s["engine_bytes"]/s["n"]:.0f}')
PY
}
timed() { # config start events engine outdir [sets...]
  local cfg=$1 start=$2 events=$3 engine=$4 dir=$5; shift 5
  "$bin" run $cfg "$@" --set init.kind=file --set init.file="$start" --set run.max_events="$events" \
      --set run.equilibrate=1e9 --set engine.kind="$engine" --out "$dir" > /dev/null
}
for n in 1000 10000 100000 1000000; do
  d="$work/box-$n"
  [ -f "$d/start/final_state.xyz" ] || "$bin" run configs/box.toml --set particles.n=$n \
      --set box.packing_fraction=0.30 --set init.kind=fcc --set run.equilibrate=2 --set run.duration=0.1 \
      --out "$d/start" > /dev/null
  timed configs/box.toml "$d/start/final_state.xyz" $((20 * n)) lazy "$d/lazy"
  row box $n lazy "$d/lazy"
  timed configs/box.toml "$d/start/final_state.xyz" $((20000000 / n + 1000)) reference "$d/reference"
  row box $n reference "$d/reference"
done
# Pans at the paper's depth: N = 2175 (R/σ = 12.5) scaled with R².
for r in 12.5 25 50 100; do
  n=$(python3 -c "print(round(2175 * ($r / 12.5) ** 2))")
  d="$work/pan-$r"
  sets=(--set pan.radius_over_sigma=$r --set particles.n=$n)
  [ -f "$d/start/final_state.xyz" ] || "$bin" run "${sets[@]}" --set run.equilibrate=0.3 \
      --set run.duration=0.01 --out "$d/start" > /dev/null
  timed "" "$d/start/final_state.xyz" $((20 * n)) lazy "$d/lazy" "${sets[@]}"
  row pan $n lazy "$d/lazy"
  timed "" "$d/start/final_state.xyz" $((20000000 / n + 1000)) reference "$d/reference" "${sets[@]}"
  row pan $n reference "$d/reference"
done
column -s, -t "$out"
"$bin" figures "$work" --out "$work/figures"
