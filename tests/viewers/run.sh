#!/usr/bin/env bash
# Open panflow's trajectories and maps in OVITO and VTK (issue 7): writes one short run per
# trajectory format, installs OVITO's and VTK's Python modules from PyPI into a virtual
# environment under target/, and runs check_viewers.py. Skips, saying so, when the
# modules cannot be installed (no network to PyPI); fails when a check fails.
#   usage: tests/viewers/run.sh [BINARY]   (from the repository root)
set -euo pipefail
bin=${1:-target/ci/panflow}
work=target/viewers
venv=target/viewer-venv
mkdir -p "$work"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import vtk, ovito' 2>/dev/null; then
  if ! { python3 -m venv "$venv" && "$venv/bin/pip" install -q vtk ovito; } >"$work/pip.log" 2>&1; then
    echo "viewers: SKIPPED: could not install vtk and ovito from PyPI (see $work/pip.log)"
    exit 0
  fi
fi
for f in xyz vtk lammps; do
  rm -rf "$work/$f"
  "$bin" run --set particles.n=300 --set run.equilibrate=0.05 --set run.duration=0.05 \
    --set output.trajectory_every=0.02 --set output.trajectory_format=$f \
    --set run.field_snapshots=50 --set run.bottom_map=true --out "$work/$f" >/dev/null
done
# Every scene writes trajectories (issue 15): the periodic box in both single-file
# formats, the ball.
for f in xyz lammps; do
  rm -rf "$work/box-$f"
  "$bin" run configs/box.toml --set particles.n=500 --set run.equilibrate=2 --set run.duration=3 \
    --set output.trajectory_every=1 --set run.checkpoint_every=2 \
    --set output.trajectory_format=$f --out "$work/box-$f" >/dev/null
done
rm -rf "$work/ball"
"$bin" run --set scene=ball --set run.equilibrate=0.5 --set run.duration=0.5 \
  --set output.trajectory_every=0.01 --out "$work/ball" >/dev/null
"$venv/bin/python" tests/viewers/check_viewers.py "$work/xyz" "$work/vtk" "$work/lammps" \
  "$work/box-xyz" "$work/box-lammps" "$work/ball"
# A state written by OVITO starts a panflow run.
"$bin" run --set particles.n=300 --set run.equilibrate=0.01 --set run.duration=0.01 \
  --set init.kind=file --set init.file=\"$work/xyz/ovito_export.xyz\" --out "$work/from-ovito" >/dev/null
echo "ok   panflow runs from OVITO's export: $(grep -o '"events": [0-9]*' "$work/from-ovito/summary.json")"
