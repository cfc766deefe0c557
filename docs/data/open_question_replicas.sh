#!/usr/bin/env bash
# Issue 31's rerun of the open question (docs/data/open_question.sh) with replicas: three
# independent runs at the paper's own point (25.5 Hz, 144°, N = 2175) and at the
# laboratory pan's rolling point (20 Hz, α = 150°, N = 33 300, A_c = 0.5σ), pure and
# beating, after a spin-up of 3 s (the first rerun's 1 s left the laboratory pan
# drifting), then the same 6 s of averaging sampled every ms.
#   usage: docs/data/open_question_replicas.sh [OUT]   (PANFLOW=binary)
# Then docs/data/open_question.py --replicas OUT > docs/data/open_question_replicas.csv.
set -euo pipefail
bin=${PANFLOW:-target/release/panflow}
out=${1:-open-question-replicas}
common=(--set run.equilibrate=3 --set run.duration=6 --set run.surface_waves=true
  --set run.stream_function=true --replicas 3)
declare -A drive=(
  [pure]=""
  [beat1]="--set forcing.beat_hz=1 --set forcing.beat_depth=0.03 --set forcing.beat_phase_rad=0.03"
  [beat4]="--set forcing.beat_hz=4 --set forcing.beat_depth=0.03 --set forcing.beat_phase_rad=0.03"
)
for b in pure beat1 beat4; do
  # shellcheck disable=SC2086
  "$bin" sweep -q "${common[@]}" ${drive[$b]} --frequencies 25.5 --alphas 144 \
    --out "$out/paper-$b"
done
for b in pure beat4 beat1; do
  # shellcheck disable=SC2086
  "$bin" sweep configs/experiment.toml -q "${common[@]}" ${drive[$b]} \
    --set pan.orbit_over_sigma=0.5 --frequencies 20 --alphas 150 --out "$out/lab-$b"
done
