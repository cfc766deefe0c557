#!/usr/bin/env bash
# Open panflow's trajectories and maps in OVITO and VTK (issue 7): writes one short run per
# trajectory format, installs OVITO's and VTK's Python modules from PyPI into a virtual
# environment under target/, and runs check_viewers.py. Skips, saying so, when the
# modules cannot be installed (no network to PyPI); fails when a check fails.
#   usage: tests/viewers/run.sh [BINARY]   (from the repository root)
set -euo pipefail
bin=${1:-target/release/panflow}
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
"$venv/bin/python" tests/viewers/check_viewers.py "$work/xyz" "$work/vtk" "$work/lammps"
# A state written by OVITO starts a panflow run.
"$bin" run --set particles.n=300 --set run.equilibrate=0.01 --set run.duration=0.01 \
  --set init.kind=file --set init.file=\"$work/xyz/ovito_export.xyz\" --out "$work/from-ovito" >/dev/null
echo "ok   panflow runs from OVITO's export: $(grep -o '"events": [0-9]*' "$work/from-ovito/summary.json")"
