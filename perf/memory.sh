#!/usr/bin/env bash
# Memory of a sweep against one run alone (issue 22): for each N, one run alone and a
# sweep of two points at a time (two frequencies at one alpha, so both run at once), the
# process's peak RSS of each (GNU time), and each point's own heap peak and engine tables
# from its summary.json. The sweep's peak must stay within 2.5x the run's at every N.
# Writes target/memory/memory.csv; copying a result into perf/ is a deliberate step.
#   usage: perf/memory.sh [BINARY]   (from the repository root; about 5 minutes)
set -euo pipefail
bin=$(realpath "${1:-target/ci/panflow}")
work=target/memory
mkdir -p "$work"
csv=$work/memory.csv
echo "system,n,alone_peak_rss_mib,sweep_peak_rss_mib,ratio,point_heap_peak_mib,point_engine_mib" > "$csv"
peak() { # time file -> MiB
  python3 -c "import sys;print(round(int(open(sys.argv[1]).read().split()[0])/1024,1))" "$1"
}
case_() { # name config f1 f2 alpha sets...
  local name=$1 cfg=$2 f1=$3 f2=$4 a=$5; shift 5
  local args=("$@")
  rm -rf "$work/$name-alone" "$work/$name-sweep"
  /usr/bin/time -o "$work/$name-alone.time" -f "%M" "$bin" run $cfg "${args[@]}" \
      --set forcing.frequency_hz="$f1" --set forcing.alpha_deg="$a" --out "$work/$name-alone" -q >/dev/null 2>&1
  /usr/bin/time -o "$work/$name-sweep.time" -f "%M" "$bin" sweep $cfg "${args[@]}" \
      --frequencies "$f1,$f2" --alphas "$a" --out "$work/$name-sweep" >/dev/null 2>&1
  python3 - "$name" "$work/$name-alone" "$(peak "$work/$name-alone.time")" "$(peak "$work/$name-sweep.time")" "$work/$name-sweep" >> "$csv" <<'PY'
import glob, json, sys
name, alone, a, s, sweep = sys.argv[1:]
run = json.load(open(f"{alone}/summary.json"))
pts = [json.load(open(p)) for p in sorted(glob.glob(f"{sweep}/points/*/summary.json"))]
heap = max((p.get("heap_peak_bytes") or 0) for p in pts) / 2**20
eng = max(p["engine_bytes"] for p in pts) / 2**20
print(f"{name},{run['n']},{a},{s},{float(s)/float(a):.2f},{heap:.1f},{eng:.1f}")
PY
}
case_ paper "" 25.5 27 144 --set run.equilibrate=0.5 --set run.duration=0.2
case_ large configs/large.toml 25.5 27 144 --set run.equilibrate=0.2 --set run.duration=0.05
case_ laboratory configs/experiment.toml 15 17.5 120 --set run.equilibrate=0.2 --set run.duration=0.05
column -s, -t "$csv"
