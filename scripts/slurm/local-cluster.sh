#!/usr/bin/env bash
# A single-node Slurm on this machine, for fairl's tests and CI (docs/sweeps-and-clusters.md).
#
#   scripts/slurm/local-cluster.sh up      # install (apt) if missing, configure, start, wait idle
#   eval "$(scripts/slurm/local-cluster.sh env)"   # SLURM_CONF for sbatch, squeue, sinfo, ...
#   scripts/slurm/local-cluster.sh down    # cancel its jobs, stop what `up` started, remove it
#
# Everything lives in one folder, $FAIRL_SLURM_DIR (default /tmp/fairl-slurm): slurm.conf, a munge
# key and socket of its own, the controller's state, slurmd's spool, the logs and the pid files.
# The one thing outside it: where /etc/slurm/slurm.conf does not exist, a link there to this
# slurm.conf, so that sbatch & co. find the cluster without SLURM_CONF (`down` removes it). No
# systemd is needed (the daemons are started directly), so it runs as root in a container. The node is this machine with its CPUs (nproc) and 90 % of its
# memory; one partition, `debug`, the default. `down` stops exactly the processes whose pid files
# `up` wrote, checking each pid's command name first.
#
# The daemons run as root (SlurmUser=root, SlurmdUser=root); in a container without cgroups or
# systemd, Slurm tracks job processes through /proc (proctrack/linuxproc) and binds no tasks
# (task/none). ReturnToService=2 returns the node to service when it registers again.
set -euo pipefail

dir=${FAIRL_SLURM_DIR:-/tmp/fairl-slurm}
conf=$dir/slurm.conf
system_conf=/etc/slurm/slurm.conf
# Ports away from Slurm's defaults (6817/6818), so that a real Slurm on the machine is untouched.
ctld_port=${FAIRL_SLURM_CTLD_PORT:-16817}
slurmd_port=${FAIRL_SLURM_SLURMD_PORT:-16818}

say() { echo "local-cluster: $*" >&2; }
die() { say "$*"; exit 1; }

install_if_missing() {
  local missing=()
  for cmd in munged slurmctld slurmd sbatch; do
    command -v "$cmd" >/dev/null 2>&1 || missing+=("$cmd")
  done
  [ ${#missing[@]} -eq 0 ] && return
  if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    die "${missing[*]} not found; install Slurm and munge (Debian: apt-get install slurm-wlm munge) and run this again"
  fi
  say "installing slurm-wlm and munge (apt) for ${missing[*]}"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
}

# Whether $dir is this script's (its slurm.conf says so), so that `down` may remove it.
ours() {
  [ -f "$conf" ] && grep -q '^# Written by scripts/slurm/local-cluster.sh' "$conf"
}

# The pid in pid file $1 when it is a live process named $2 (the command name, up to 15 chars).
live_pid() {
  local file=$1 name=$2 pid
  [ -f "$file" ] || return 1
  pid=$(tr -dc '0-9' <"$file")
  [ -n "$pid" ] && [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$name" ] || return 1
  echo "$pid"
}

write_conf() {
  local host cpus mem_mb
  host=$(hostname -s)
  cpus=$(nproc)
  mem_mb=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
  cat >"$conf" <<EOF
# Written by scripts/slurm/local-cluster.sh: one node (this machine), state under $dir.
ClusterName=fairl-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
# Start the next batch job as soon as one ends (the default waits up to 3 s, which on one node
# of two CPUs tripled the time of an array of short tasks).
SchedulerParameters=batch_sched_delay=0
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmdParameters=config_overrides
# A cancelled task gets SIGTERM, then SIGKILL 5 s later (Slurm's default waits 30 s).
KillWait=5
MinJobAge=60
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
  local key=$dir/munge/munge.key
  mkdir -p "$dir/munge"
  chmod 755 "$dir/munge"
  if command -v mungekey >/dev/null 2>&1; then
    mungekey --create --keyfile="$key" --force >/dev/null
  else
    dd if=/dev/urandom of="$key" bs=1024 count=1 status=none
  fi
  chmod 400 "$key"
  munged --force --key-file="$key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/run/munged.pid" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed"
}

wait_idle() {
  local i state
  for i in $(seq 1 60); do
    state=$(SLURM_CONF=$conf sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true)
    if [ "$state" = idle ]; then
      return 0
    fi
    sleep 1
  done
  say "the node did not become idle in 60 s (state: ${state:-none}); logs in $dir/log:"
  tail -n 20 "$dir"/log/*.log >&2 || true
  return 1
}

up() {
  install_if_missing
  if live_pid "$dir/run/slurmctld.pid" slurmctld >/dev/null; then
    say "already up ($dir); \`$0 down\` stops it"
    wait_idle
    return
  fi
  if [ -d "$dir" ] && [ -n "$(ls -A "$dir")" ] && ! ours; then
    die "$dir exists and is not a folder of this script; set FAIRL_SLURM_DIR to another"
  fi
  # What an earlier `up` may have left running (a munged whose slurmctld died) goes first.
  if [ -d "$dir" ]; then down; fi
  mkdir -p "$dir"/{state,spool,log,run}
  write_conf
  start_munge
  slurmctld -f "$conf" -c
  slurmd -f "$conf"
  if ! wait_idle; then
    down
    exit 1
  fi
  # Slurm's commands read SLURM_CONF, else /etc/slurm/slurm.conf: where the latter is free, a
  # link to this cluster's makes `sbatch` work without SLURM_CONF (`down` removes it).
  if [ ! -e "$system_conf" ] && [ ! -L "$system_conf" ] && [ -w "$(dirname "$system_conf")" ]; then
    ln -s "$conf" "$system_conf"
    say "up: node $(hostname -s), $(nproc) CPUs, partition debug; state in $dir ($system_conf links to its slurm.conf)"
  else
    say "up: node $(hostname -s), $(nproc) CPUs, partition debug; state in $dir"
    say "for sbatch, squeue, sinfo and fairl sweep --slurm: export SLURM_CONF=$conf"
  fi
}

down() {
  if [ -f "$conf" ] && live_pid "$dir/run/slurmctld.pid" slurmctld >/dev/null; then
    # Jobs first, so that no slurmstepd of ours outlives slurmd.
    local jobs
    jobs=$(SLURM_CONF=$conf squeue -h -o '%A' 2>/dev/null || true)
    if [ -n "$jobs" ]; then
      # shellcheck disable=SC2086
      SLURM_CONF=$conf scancel $jobs 2>/dev/null || true
      for _ in $(seq 1 20); do
        [ -z "$(SLURM_CONF=$conf squeue -h -o '%A' 2>/dev/null || true)" ] && break
        sleep 1
      done
    fi
  fi
  local name pid
  for name in slurmd slurmctld munged; do
    if pid=$(live_pid "$dir/run/$name.pid" "$name"); then
      kill "$pid"
      for _ in $(seq 1 50); do
        [ -d "/proc/$pid" ] || break
        sleep 0.1
      done
      if [ -d "/proc/$pid" ]; then
        say "$name ($pid) did not stop on SIGTERM; sending SIGKILL"
        kill -9 "$pid" 2>/dev/null || true
      fi
    fi
  done
  if [ -L "$system_conf" ] && [ "$(readlink "$system_conf")" = "$conf" ]; then
    rm -f "$system_conf"
  fi
  if ours; then
    rm -rf "$dir"
  elif [ -d "$dir" ]; then
    say "$dir has no slurm.conf of this script; left as it is"
  fi
  say "down"
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  env) echo "export SLURM_CONF=$conf" ;;
  *)
    echo "usage: $0 up|down|env   (folder: \$FAIRL_SLURM_DIR, default /tmp/fairl-slurm)" >&2
    exit 2
    ;;
esac
