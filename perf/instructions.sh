#!/usr/bin/env bash
# Instructions per event (callgrind), the machine-independent cost of the serial hot
# path (issue 32): for each scene, two runs from the same start that differ only in their
# event budget (E1 and E2), so that the set-up cancels: (I(E2) − I(E1)) / (E2 − E1).
#   box: N = 32 000, η = 0.50 from an FCC lattice, the issue's box (and the peer's);
#   pan: the embedded default scene (the paper's point), from its pour.
# Callgrind counts what the binary executes, so the figure is the same on any x86-64
# machine for the same binary and libraries; the wall clock is not.
#
#   usage: perf/instructions.sh [BINARY]            print a row per scene
#          perf/instructions.sh --guard [BINARY]    the CI guard: fail when the box's
#                                                    figure is over 5% above the one
#                                                    kept in perf/instructions.csv
set -euo pipefail
guard=0
if [ "${1:-}" = "--guard" ]; then guard=1; shift; fi
bin=$(realpath "${1:-target/ci/panflow}")
cd "$(dirname "$0")/.."
work=target/instructions
mkdir -p "$work"
box=(configs/box.toml --set particles.n=32000 --set box.packing_fraction=0.5
     --set init.kind=fcc --set run.equilibrate=1e9)
pan=(--set run.equilibrate=1e9)
count() { # scene, events, args...
  local scene=$1 e=$2; shift 2
  local f="$work/callgrind-$scene-$e.out"
  valgrind --tool=callgrind --callgrind-out-file="$f" "$bin" run "$@" \
      --set run.max_events="$e" --out "$work/run" -q >/dev/null 2>&1
  awk '/^summary:|^totals:/ {print $2; exit}' "$f"
}
per_event() { # scene, e1, e2, args...
  local scene=$1 e1=$2 e2=$3; shift 3
  local i1 i2
  i1=$(count "$scene" "$e1" "$@"); i2=$(count "$scene" "$e2" "$@")
  python3 -c "print(f'{($i2 - $i1) / ($e2 - $e1):.1f}')"
}
box_ipe=$(per_event box "${BOX_E1:-500000}" "${BOX_E2:-1500000}" "${box[@]}")
if [ "$guard" = 1 ]; then
  kept=$(awk -F, '$1 == "box" {print $2}' perf/instructions.csv)
  python3 - "$box_ipe" "$kept" <<'PY'
import sys
now, kept = map(float, sys.argv[1:])
ratio = now / kept
print(f"instructions per event, box N = 32000: {now:.0f} against {kept:.0f} kept ({ratio:.3f}x, at most 1.05x)")
sys.exit(0 if ratio <= 1.05 else 1)
PY
  exit
fi
pan_ipe=$(per_event pan "${PAN_E1:-200000}" "${PAN_E2:-600000}" "${pan[@]}")
echo "scene,instructions_per_event"
echo "box,$box_ipe"
echo "pan,$pan_ipe"
