#!/usr/bin/env bash
# CI stage (issue 23): a study sharded over a real Slurm cluster.
#
# Installs Slurm and MUNGE from the Debian packages (slurm-wlm, munge) if
# absent, starts a one-node cluster on this machine (munged, slurmctld and
# slurmd started directly: there is no systemd), submits a small sweep as a
# job array of shards plus the dependent merge job (scripts/slurm/submit.sh),
# waits for the merge (bounded), and checks that the merged result equals
# the same sweep run unsharded (every file byte for byte, sweep.json apart
# from its provenance). Then validates the Kubernetes Indexed Job manifests
# against the batch/v1 Job schema (no cluster here to run them).
#
#   .ci/studies.sh PATH/TO/plant-sim
set -euo pipefail
cd "$(dirname "$0")/.."
plant_sim=$(realpath "${1:?usage: .ci/studies.sh PATH/TO/plant-sim}")
deadline_s=${STUDIES_TIMEOUT_S:-180}

if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge
fi
slurmctld -V

work=$(mktemp -d /tmp/odin-slurm.XXXXXX)
chmod 755 "$work"
pids=()
cleanup() {
  for f in "$work"/slurmd.pid "$work"/slurmctld.pid "$work"/munge/munged.pid; do
    [ -s "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
  done
  sleep 1
  rm -rf "$work"
}
trap cleanup EXIT

# MUNGE: a key of its own, owned by munge (0400), its socket under $work.
mkdir -p "$work/munge"
chown munge: "$work/munge"
chmod 711 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chown munge: "$work/munge/munge.key"
chmod 400 "$work/munge/munge.key"
mkdir -p /run/munge && chown munge: /run/munge
su -s /bin/sh munge -c "munged --key-file=$work/munge/munge.key --socket=$work/munge/munge.socket --pid-file=$work/munge/munged.pid --log-file=$work/munge/munged.log --seed-file=$work/munge/munge.seed"
export MUNGE_SOCKET="$work/munge/munge.socket"

host=$(hostname -s)
mem=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
cat > "$work/slurm.conf" <<CONF
ClusterName=odin-ci
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$host CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
mkdir -p "$work/state" "$work/spool"
export SLURM_CONF="$work/slurm.conf"
slurmctld
slurmd
for _ in $(seq 1 30); do
  sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed)' && break
  sleep 1
done
sinfo

# The study: 2 × 2 points × every method, one seed per point, 10 s runs; 2 shards.
args=(sweep --scenario case1 --set duration_s=10 --axis 'fault[0].severity=0,1' --axis 'fault[0].thruster=1,2' --method all --runs 1)
study="$work/study"
merge_job=$(PLANT_SIM="$plant_sim" scripts/slurm/submit.sh 2 "$study" "${args[@]}")
echo "submitted: the array and merge job $merge_job"
t0=$SECONDS
while [ -n "$(squeue -h 2>/dev/null)" ]; do
  if [ $((SECONDS - t0)) -gt "$deadline_s" ]; then
    squeue
    tail -n 30 "$work"/slurmctld.log "$work"/slurmd.log || true
    echo "error: the Slurm jobs did not finish within $deadline_s s" >&2
    exit 1
  fi
  sleep 1
done
echo "Slurm jobs done in $((SECONDS - t0)) s"
cat "$study"/slurm-*.out 2>/dev/null || true
test -f "$study/merged/sweep.json" || { echo "error: no merged sweep (the merge job failed?)" >&2; exit 1; }
"$plant_sim" "${args[@]}" --out "$work/unsharded" --json >/dev/null
for f in "$work"/unsharded/*; do
  n=$(basename "$f")
  if [ "$n" = sweep.json ]; then
    python3 - "$f" "$study/merged/$n" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
a.pop("provenance"); b.pop("provenance")
sys.exit(0 if a == b else "sweep.json: the merged result differs from the unsharded run")
PY
  else
    cmp "$f" "$study/merged/$n"
  fi
done
ls "$study"
echo "the merge of the Slurm array's $(ls -d "$study"/shard-* | wc -l) shards equals the unsharded run"

echo "-- Kubernetes Indexed Job: schema check only (no cluster here)"
python3 scripts/k8s/check_job.py scripts/k8s/sweep-indexed-job.yaml scripts/k8s/merge-job.yaml
