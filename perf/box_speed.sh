#!/usr/bin/env bash
# Speed of the elastic box, N = 32000, one thread, at eta = 0.45 and 0.50.
# Makes each dense start once (Lubachevsky-Stillinger), then times RUNS engine-only runs
# from it and prints the best and median collisions per CPU-second. The machine is shared
# and noisy: the median of several runs is the figure to quote, the best shows the
# undisturbed speed.
#   usage: perf/box_speed.sh [RUNS] [BINARY]   (from the repository root)
set -euo pipefail
runs=${1:-5}
bin=${2:-target/release/panflow}
work=${WORK:-/tmp/panflow-box-speed}
mkdir -p "$work"
[ -x "$bin" ] || cargo build --release
for eta in 0.45 0.50; do
  start="$work/start-$eta/final_state.xyz"
  [ -f "$start" ] || "$bin" run configs/box.toml --set particles.n=32000 --set box.packing_fraction=$eta \
      --set run.equilibrate=2 --set run.duration=1 --out "$work/start-$eta" > /dev/null
  : > "$work/rates-$eta"
  for _ in $(seq "$runs"); do
    "$bin" run configs/box.toml --set init.kind=file --set init.file="$start" --set run.equilibrate=0 \
        --set run.duration=2 --out "$work/timing" > /dev/null
    python3 -c "import json;print(json.load(open('$work/timing/summary.json'))['collisions_per_cpu_second'])" >> "$work/rates-$eta"
  done
  sort -g "$work/rates-$eta" | awk -v eta=$eta '{a[NR]=$1} END {printf "eta = %s: median %.3f M, best %.3f M collisions per CPU-second (%d runs)\n", eta, a[int((NR+1)/2)]/1e6, a[NR]/1e6, NR}'
done
