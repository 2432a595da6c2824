#!/usr/bin/env bash
# A real cluster run on this machine: starts a private single-node Slurm
# (munged, slurmctld and slurmd on loopback ports, with a configuration, state
# and logs in a temporary folder), caches the correspondence once, submits a
# job array of 4 shards of a retarget and a merge job that waits for the array
# (--dependency=afterok), then checks that the merged file equals a
# single-process run byte for byte. Stops only the daemons it started, by
# their pid files, and removes its folder.
#   bash scripts/slurm_demo.sh          (needs a build; as root; Debian's
#                                        slurm-wlm and munge, which setup.sh installs)
# The job: MakeHuman's head -> ICT's face with markers (data/, or $KEYSMITH_DATA), or
# the bundled ICT example when the shared data are not there. Exit 0 when the
# merged output is identical, 1 when it is not; when Slurm cannot be set up
# here (not installed, not root), 77, which CTest counts as skipped, or 2
# under CI (CI=true), where the demo must run.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
K=$root/build/tools/keysmith
cannot_run() {
  echo "slurm_demo: $1" >&2
  if [ -n "${CI:-}" ]; then exit 2; else exit 77; fi
}
for tool in munged slurmctld slurmd sbatch squeue sinfo; do
  command -v $tool > /dev/null || cannot_run "$tool not found (bash scripts/setup.sh installs slurm-wlm and munge)"
done
[ "$(id -u)" -eq 0 ] || cannot_run "needs root (SlurmUser=root, a private munged)"
[ -x "$K" ] || { echo "slurm_demo: build first (bash scripts/setup.sh)" >&2; exit 2; }

T=$(mktemp -d /tmp/keysmith_slurm.XXXXXX)
chmod 700 "$T"
stop() {
  for daemon in slurmd slurmctld munged; do
    if [ -f "$T/$daemon.pid" ]; then kill "$(cat "$T/$daemon.pid")" 2> /dev/null || true; fi
  done
  sleep 1
  for daemon in slurmd slurmctld munged; do
    if [ -f "$T/$daemon.pid" ]; then kill -9 "$(cat "$T/$daemon.pid")" 2> /dev/null || true; fi
  done
  rm -rf "$T"
}
trap stop EXIT
trap 'exit 130' INT TERM  # so that a stopped demo still stops its daemons
fail_setup() {
  echo "slurm_demo: $1" >&2
  for log in "$T"/*.log; do [ -f "$log" ] && { echo "--- $log" >&2; tail -n 20 "$log" >&2; }; done
  exit 2
}

# munge: its own key, socket, pid, seed and log in $T.
dd if=/dev/urandom of="$T/munge.key" bs=1 count=1024 status=none
chmod 400 "$T/munge.key"
munged --force --key-file="$T/munge.key" --socket="$T/munge.socket" --pid-file="$T/munged.pid" \
  --seed-file="$T/munge.seed" --log-file="$T/munged.log" || fail_setup "munged did not start"

# Slurm on two free loopback ports.
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
host=$(hostname -s)
mkdir -p "$T/state" "$T/spool"
cat > "$T/slurm.conf" << CONF
ClusterName=keysmith-demo
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$T/munge.socket
SlurmctldPort=$(port)
SlurmdPort=$(port)
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=demo Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$T/slurm.conf
slurmctld -f "$SLURM_CONF" || fail_setup "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail_setup "slurmd did not start"
for _ in $(seq 60); do
  [ "$(sinfo -h -o %T 2> /dev/null | head -n 1)" = idle ] && break
  sleep 0.5
done
[ "$(sinfo -h -o %T 2> /dev/null | head -n 1)" = idle ] || fail_setup "the node did not become idle"
echo "slurm_demo: Slurm $(sinfo -V | cut -d' ' -f2) up on $host, $(nproc) CPUs"

# The job, as a farm runs it: inputs on a shared disk ($T here), the
# correspondence solved once before the array, every shard resumable.
D="${KEYSMITH_DATA:-$root/data}"
if [ -f "$D/makehuman/makehuman_head.glb" ]; then
  job=(retarget --source "$D/makehuman/makehuman_head.glb" --target "$D/ict/ict_face.glb"
       --markers "$D/markers_makehuman_head_to_ict_face.txt" --pairs "$D/pairs_makehuman_head_to_ict.tsv"
       --examples jawOpen,eyeBlinkLeft,mouthSmileLeft,mouthPucker,browInnerUp
       --correspondence "$T/mh_ict.corr" --backend cpu)
  echo "slurm_demo: MakeHuman head -> ICT face, 4 shards"
else
  job=(retarget --source "$root/examples/ict_face/source.glb" --target "$root/examples/ict_face/target.glb" --backend cpu)
  echo "slurm_demo: the bundled ICT example, 4 shards"
fi
"$K" "${job[@]}" --out "$T/single.glb" --quiet
mkdir -p "$T/parts" "$T/logs"
printf -v quoted '%q ' "${job[@]}"
array=$(sbatch --parsable --array=1-4 --cpus-per-task=1 --output="$T/logs/shard_%a.log" --chdir="$T" \
  --wrap="$K $quoted --out $T/parts/out.\$SLURM_ARRAY_TASK_ID.glb --shard \$SLURM_ARRAY_TASK_ID/4 --resume --threads 1")
merge=$(sbatch --parsable --dependency=afterok:"$array" --output="$T/logs/merge.log" --chdir="$T" \
  --wrap="$K merge --out $T/merged.glb $T/parts/out.1.glb $T/parts/out.2.glb $T/parts/out.3.glb $T/parts/out.4.glb")
echo "slurm_demo: submitted array $array (4 shards) and merge $merge (afterok)"
for _ in $(seq 600); do
  [ -z "$(squeue -h -j "$array,$merge" 2> /dev/null)" ] && break
  sleep 0.5
done
for log in "$T"/logs/*.log; do echo "--- $(basename "$log")"; tail -n 3 "$log"; done
if [ -f "$T/merged.glb" ] && cmp -s "$T/merged.glb" "$T/single.glb"; then
  echo "slurm_demo: merged shards are identical to the single run ($(stat -c %s "$T/merged.glb") bytes)"
  exit 0
fi
echo "slurm_demo: the merged output is missing or differs from the single run" >&2
exit 1
