#!/usr/bin/env bash
# Stops the cluster tools/slurm-up.sh started under BASE, by PID only: cancels every job, kills
# the job processes slurmd still lists (proctrack/linuxproc does not), then slurmd, slurmctld and
# munged, each with TERM and, after 15 s, KILL.
# Usage: tools/slurm-down.sh BASE
set -uo pipefail
base="$(realpath -m "${1:?usage: tools/slurm-down.sh BASE}")"
export SLURM_CONF="$base/etc/slurm.conf"
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

stop_pid_file() {
  local file="$1" pid
  [ -f "$file" ] || return 0
  pid="$(cat "$file")"
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 0
  $SUDO kill -TERM "$pid"
  for _ in $(seq 150); do
    kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.1
  done
  $SUDO kill -KILL "$pid" 2>/dev/null || true
}

if [ -f "$SLURM_CONF" ] && [ -f "$base/run/slurmctld.pid" ]; then
  scancel --full --user="$(id -un)" 2>/dev/null || true
  for _ in $(seq 100); do
    [ -z "$(squeue -h 2>/dev/null)" ] && break
    sleep 0.1
  done
  for pid in $(scontrol listpids 2>/dev/null | awk 'NR > 1 && $1 ~ /^[0-9]+$/ { print $1 }'); do
    $SUDO kill -KILL "$pid" 2>/dev/null || true
  done
fi
stop_pid_file "$base/run/slurmd.pid"
stop_pid_file "$base/run/slurmctld.pid"
stop_pid_file "$base/munge/munged.pid"
