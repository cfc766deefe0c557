#!/bin/bash
# A panflow sweep as a Slurm job array: one task per state point.
#
#   panflow sweep plan [CONFIG] [--frequencies ...] [--alphas ...] --out "$SWEEP"
#   sbatch --array=0-$((POINTS - 1)) --export=ALL,SWEEP="$SWEEP" configs/slurm/sweep.sbatch
#   panflow sweep collect "$SWEEP"        # after the array: DIR/phase.csv
#
# `panflow sweep plan` prints the array range. A task that is killed (time limit,
# preemption) leaves its point to the next submission: finished points are skipped, and
# a point run with run.checkpoint_every > 0 goes on from its last checkpoint.
#SBATCH --job-name=panflow-sweep
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --output=panflow-sweep-%A_%a.log
#SBATCH --requeue
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?submit as an array: sbatch --array=0-N}"
SWEEP=${SWEEP:-panflow-sweep}
PANFLOW=${PANFLOW:-panflow}
exec "$PANFLOW" sweep run "$SWEEP" --index "$SLURM_ARRAY_TASK_ID"
