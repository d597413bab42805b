#!/usr/bin/env bash
# A one-node Slurm cluster on localhost, for the tests and for trying the
# sbatch scripts on one machine: munge and Slurm's daemons with every file
# (key, config, state, logs, sockets) in DIR, on non-default ports.
#   local_cluster.sh start DIR [CPUS]   prints the SLURM_CONF to export
#   local_cluster.sh stop DIR           stops what start started (by pid file)
# Needs root (slurmd runs jobs as their users) and Debian's slurm-wlm and munge.
set -euo pipefail
cmd=${1:?usage: local_cluster.sh start|stop DIR [CPUS]} dir=${2:?usage: local_cluster.sh start|stop DIR [CPUS]}

stop() {
  local pid
  for p in slurmd slurmctld munged; do
    [ -f "$dir/$p.pid" ] || continue
    pid=$(cat "$dir/$p.pid")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$dir/$p.pid"
  done
}

case $cmd in
stop) stop; exit 0 ;;
start) ;;
*) echo "local_cluster.sh: '$cmd' is not start or stop" >&2; exit 2 ;;
esac

[ "$(id -u)" -eq 0 ] || { echo "local_cluster.sh: needs root (slurmd and munged run as root here)" >&2; exit 1; }
for b in munged slurmctld slurmd sinfo; do
  command -v "$b" >/dev/null || { echo "local_cluster.sh: $b not installed (scripts/setup.sh installs slurm-wlm and munge)" >&2; exit 1; }
done
cpus=${3:-$(nproc)}
mem_mb=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 9 / 10))
mkdir -p "$dir"/{state,spool,log}
dir=$(cd "$dir" && pwd)
host=$(hostname -s)
# Ports from the folder's name, so two clusters (two test runs) do not meet.
base=$((17000 + $(printf '%s' "$dir" | cksum | cut -d' ' -f1) % 4000 * 2))

head -c 1024 /dev/urandom > "$dir/munge.key"
chmod 400 "$dir/munge.key"
munged --key-file "$dir/munge.key" --socket "$dir/munge.socket" --pid-file "$dir/munged.pid" \
  --log-file "$dir/log/munged.log" --seed-file "$dir/munge.seed" --force

cat > "$dir/slurm.conf" <<CONF
ClusterName=fxrlocal
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF

export SLURM_CONF=$dir/slurm.conf
slurmctld -f "$dir/slurm.conf" || { stop; echo "local_cluster.sh: slurmctld did not start (see $dir/log)" >&2; exit 1; }
slurmd -f "$dir/slurm.conf" || { stop; echo "local_cluster.sh: slurmd did not start (see $dir/log)" >&2; exit 1; }
for _ in $(seq 100); do
  if sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
    echo "$dir/slurm.conf"
    exit 0
  fi
  sleep 0.2
done
stop
echo "local_cluster.sh: the node did not come up within 20 s (see $dir/log)" >&2
exit 1
