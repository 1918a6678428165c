#!/usr/bin/env bash
# Starts a private single-node Slurm cluster without systemd (its own munge key and socket, state,
# spool and logs under BASE; proctrack/linuxproc, task/none, no accounting database), installing
# Debian's slurmctld, slurmd, slurm-client and munge first if they are missing (root or sudo).
# Prints the SLURM_CONF to export. Stop it with tools/slurm-down.sh BASE (by PID only).
# BASE's parent folders must be traversable by the munge user (mode o+x).
# Usage: tools/slurm-up.sh BASE    (ports: SLURMCTLD_PORT, default 6817; SLURMD_PORT, default 6818)
set -euo pipefail
base="$(realpath -m "${1:?usage: tools/slurm-up.sh BASE}")"
ctld_port="${SLURMCTLD_PORT:-6817}"
d_port="${SLURMD_PORT:-6818}"
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null \
   || ! command -v munged >/dev/null; then
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends slurmctld slurmd slurm-client munge
fi
# A second cluster on the same ports would send our clients to the first controller.
for port in "$ctld_port" "$d_port"; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
    echo "slurm-up: port $port is in use (another slurmctld or slurmd?); set SLURMCTLD_PORT / SLURMD_PORT" >&2
    exit 1
  fi
done

host="$(hostname -s)"
cpus="$(nproc)"
mkdir -p "$base"/{etc,state,spool,log,run,munge,munge-sock}
# munged runs as the munge user and must reach its folders (BASE's parents must be traversable too).
chmod 755 "$base"
# munged wants its key folder private and its socket folder traversable by all.
chmod 700 "$base/munge"
chmod 755 "$base/munge-sock"
$SUDO chown munge:munge "$base/munge" "$base/munge-sock"
sock="$base/munge-sock/munge.socket"
if [ ! -f "$base/munge/munge.key" ]; then
  $SUDO dd if=/dev/urandom of="$base/munge/munge.key" bs=1024 count=1 status=none
  $SUDO chown munge:munge "$base/munge/munge.key"
  $SUDO chmod 400 "$base/munge/munge.key"
fi
$SUDO runuser -u munge -- /usr/sbin/munged --key-file="$base/munge/munge.key" --socket="$sock" \
  --pid-file="$base/munge/munged.pid" --log-file="$base/munge/munged.log" --seed-file="$base/munge/munged.seed"
munge -S "$sock" -n | unmunge -S "$sock" >/dev/null

conf="$base/etc/slurm.conf"
cat > "$conf" <<CONF
ClusterName=gpurtci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$base/state
SlurmdSpoolDir=$base/spool
SlurmctldPidFile=$base/run/slurmctld.pid
SlurmdPidFile=$base/run/slurmd.pid
SlurmctldLogFile=$base/log/slurmctld.log
SlurmdLogFile=$base/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$base/log/jobcomp.txt
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
MailProg=/bin/true
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SlurmdParameters=config_overrides
KillWait=5
MinJobAge=300
InactiveLimit=0
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
export SLURM_CONF="$conf"
$SUDO /usr/sbin/slurmctld -f "$conf"
$SUDO /usr/sbin/slurmd -f "$conf"
for _ in $(seq 200); do
  if [ "$(sinfo -h -N -o %t 2>/dev/null | head -1)" = idle ]; then break; fi
  sleep 0.1
done
if [ "$(sinfo -h -N -o %t 2>/dev/null | head -1)" != idle ]; then
  echo "slurm-up: the node did not become idle; logs in $base/log" >&2
  exit 1
fi
srun -Q -t 1 true
echo "export SLURM_CONF=$conf"
