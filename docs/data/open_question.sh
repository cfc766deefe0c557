#!/usr/bin/env bash
# Issue 24's controlled runs: the paper's open question (surface waves, sectors, a
# secondary circulation) against depth and a beating drive. Every run has the laboratory
# pan's drive (configs/experiment.toml: γ = 0.6°, f = 20 Hz) with the orbit raised to the
# paper's A_c = 0.5σ, as issue 17 found the laboratory pan needs to roll; the same seed
# and protocol (1 s of forcing, then 6 s of averaging, sampled every ms), at the rolling
# point α = 150° and the heaping point α = 75°:
#
#   depth:  shallow  N = 2175,  R = 12.5σ  (H/σ = 4.0, the paper's bed)
#           deep     N = 4731,  R = 12.5σ  (H/σ = 8.7, the paper's pan filled to the lab's depth)
#           lab      N = 33300, R = 33.1σ  (H/σ = 8.7, the laboratory pan)
#   drive:  pure     the sinusoid
#           beat1    3% beats at 1 Hz (A_c and γ by 1 + 0.03 sin Ωt, phase 0.03 rad)
#           beat4    the same at 4 Hz
#
# Each (depth, drive) is one sweep of two points, so each is a job array where the
# machine is too small (`panflow sweep plan`, configs/slurm/sweep.sbatch). Then
# docs/data/open_question.py gathers docs/data/open_question.csv from the points.
#   usage: docs/data/open_question.sh [OUT]   (from the repository root; PANFLOW=binary)
set -euo pipefail
bin=${PANFLOW:-target/release/panflow}
out=${1:-open-question}
common=(--set pan.orbit_over_sigma=0.5 --set run.equilibrate=1 --set run.duration=6
  --set run.surface_waves=true --set run.stream_function=true
  --frequencies 20 --alphas 75,150)
declare -A depth=(
  [shallow]="--set particles.n=2175 --set pan.radius_over_sigma=12.5"
  [deep]="--set particles.n=4731 --set pan.radius_over_sigma=12.5"
  [lab]=""
)
declare -A drive=(
  [pure]=""
  [beat1]="--set forcing.beat_hz=1 --set forcing.beat_depth=0.03 --set forcing.beat_phase_rad=0.03"
  [beat4]="--set forcing.beat_hz=4 --set forcing.beat_depth=0.03 --set forcing.beat_phase_rad=0.03"
)
for d in shallow deep lab; do
  for b in pure beat1 beat4; do
    # shellcheck disable=SC2086
    "$bin" sweep configs/experiment.toml -q "${common[@]}" ${depth[$d]} ${drive[$b]} \
      --out "$out/$d-$b"
    for p in "$out/$d-$b"/points/*/; do
      "$bin" waves "$p" > /dev/null  # the measures with this binary's analysis
      "$bin" figures "$p" --out "$p/figures" > /dev/null
    done
  done
done
