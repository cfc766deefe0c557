#!/usr/bin/env bash
# A real single-node Slurm on this machine (issue 7): installs slurmctld, slurmd and munge
# from Debian when they are missing (needs root and apt), starts munged, slurmctld and
# slurmd on localhost without cgroups or accounting, plans a 4-point sweep, submits it
# as a job array with `sbatch --wait`, collects it, and checks that the table equals a
# local `panflow sweep` of the same points. Skips, saying so, where it cannot set up.
#   usage: tests/slurm/run.sh [BINARY]   (from the repository root)
set -euo pipefail
bin=$(realpath "${1:-target/ci/panflow}")
repo=$(pwd)
work=$(realpath -m target/slurm-test)
skip() { echo "slurm: SKIPPED: $*"; exit 0; }

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null || skip "slurm is not installed and this is not root with apt"
  mkdir -p "$repo/target"
  install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurmctld slurmd munge; }
  { install || { apt-get update -q && install; }; } >"$repo/target/slurm-apt.log" 2>&1 \
    || skip "apt-get could not install slurmctld slurmd munge (see target/slurm-apt.log)"
fi
[ "$(id -u)" = 0 ] || skip "starting slurmd needs root"

rm -rf "$work"; mkdir -p "$work"/{state,spool,run}
node=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
export SLURM_CONF="$work/slurm.conf"
cat >"$SLURM_CONF" <<CONF
ClusterName=panflow-test
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF

cleanup() {
  scancel --quiet --user=root 2>/dev/null || true
  for p in slurmd slurmctld; do
    [ -f "$work/run/$p.pid" ] && kill "$(cat "$work/run/$p.pid")" 2>/dev/null || true
  done
}
trap cleanup EXIT

# munge: the Debian package made a key; run the daemon as its own user.
if ! pgrep -x munged >/dev/null; then
  mkdir -p /run/munge && chown munge:munge /run/munge 2>/dev/null || true
  runuser -u munge -- /usr/sbin/munged 2>"$work/munged.err" || /usr/sbin/munged --force 2>>"$work/munged.err" \
    || skip "munged would not start ($(cat "$work/munged.err"))"
fi
slurmctld || skip "slurmctld would not start (see $work/slurmctld.log)"
slurmd -N "$node" || skip "slurmd would not start (see $work/slurmd.log)"
for _ in $(seq 60); do
  sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 1
done
sinfo -h -o '%T' | grep -qE '^(idle|mixed|allocated)' || { sinfo; tail -20 "$work/slurmd.log"; echo "slurm: FAILED: the node never came up"; exit 1; }

# Four short points of the paper's pan, planned once, run by the array, collected.
grid=(--set particles.n=300 --set pan.radius_over_sigma=6 --set run.equilibrate=0.05
      --set run.duration=0.05 --set run.blocks=5 --frequencies 15,25.5 --alphas 0,144)
"$bin" sweep plan "${grid[@]}" --out "$work/sweep"
(cd "$work" && sbatch --wait --array=0-3 --export=ALL,SWEEP="$work/sweep",PANFLOW="$bin" \
  "$repo/configs/slurm/sweep.sbatch")
"$bin" sweep collect "$work/sweep"
"$bin" sweep "${grid[@]}" --out "$work/local" >/dev/null 2>&1

# Equal tables, but for the wall-time column, the 13th (the machine's load).
strip() { cut -d, -f1-12,14- "$1"; }
if diff <(strip "$work/sweep/phase.csv") <(strip "$work/local/phase.csv"); then
  echo "slurm: the job array's table equals the local sweep's ($(($(wc -l <"$work/sweep/phase.csv") - 1)) points)"
else
  echo "slurm: FAILED: the job array's table differs from the local sweep's"
  exit 1
fi
