#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for the farm tests and benches.
#
#   tests/farm/slurm.sh check        exits 1, naming them, when commands the cluster needs are missing
#   tests/farm/slurm.sh install      Debian's slurm-wlm and munge (apt, as root), when missing
#   tests/farm/slurm.sh start DIR [OWNER]
#                                    writes DIR/slurm.conf and a munge key, starts munged,
#                                    slurmctld and slurmd (their pids in DIR/pids), waits
#                                    until the node is idle, and prints `export SLURM_CONF=…`;
#                                    with OWNER (a pid), a watcher stops the cluster once that
#                                    process is gone (a test killed before it could stop it)
#   tests/farm/slurm.sh stop DIR     cancels the cluster's jobs, stops exactly the daemons of
#                                    DIR/pids, and removes DIR
#
# DIR must be an empty or missing folder the caller owns (a temporary one). Nothing outside it
# is written: the daemons use their own config (`-f`), munge socket, ports (free ones, picked
# at start), state, spool and log folders under DIR, so several clusters can run side by side
# and none touches /etc. Client commands find the cluster through SLURM_CONF=DIR/slurm.conf.
# Every wait is bounded (SLURM_START_TIMEOUT seconds, 60 by default); on a failure the
# daemons' logs are printed and what was started is stopped.
set -euo pipefail

timeout_s=${SLURM_START_TIMEOUT:-60}
# Debian puts the daemons in /usr/sbin, which a user's PATH may lack.
export PATH="$PATH:/usr/sbin:/sbin"
needed=(munged slurmctld slurmd sbatch sinfo scontrol scancel squeue python3)

die() {
    echo "slurm.sh: $*" >&2
    exit 1
}

logs() {
    local dir=$1 f
    for f in "$dir"/log/*; do
        [ -f "$f" ] || continue
        echo "----- $f (last 40 lines) -----" >&2
        tail -n 40 "$f" >&2
    done
}

missing() {
    local cmd
    for cmd in "${needed[@]}"; do
        command -v "$cmd" >/dev/null 2>&1 || echo "$cmd"
    done
}

check() {
    local missing
    missing=$(missing | tr '\n' ' ')
    [ -z "$missing" ] || die "not installed: ${missing% } (run: $0 install, as root)"
}

install() {
    local missing
    missing=$(missing | tr '\n' ' ')
    [ -z "$missing" ] && return 0
    [ "$(id -u)" -eq 0 ] || die "missing ${missing% }: install Debian's slurm-wlm and munge as root"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
    check
}

# A TCP port nobody listens on now (the kernel's choice).
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Waits until `$@` succeeds, at most $timeout_s seconds.
wait_for() {
    local what=$1
    shift
    local deadline=$((SECONDS + timeout_s))
    until "$@" >/dev/null 2>&1; do
        if [ $SECONDS -ge $deadline ]; then
            echo "slurm.sh: timed out after $timeout_s s waiting for $what" >&2
            return 1
        fi
        sleep 0.2
    done
}

# Starts a daemon in the foreground of its own, detached from the caller's stdio (a test that
# captures output would otherwise wait for the daemon to exit), and records its pid.
spawn() {
    local dir=$1 name=$2
    shift 2
    "$@" </dev/null >>"$dir/log/$name.out" 2>&1 &
    echo "$name $!" >>"$dir/pids"
}

# A failed start: the logs, and the daemons started so far stopped.
abort() {
    logs "$1"
    stop_daemons "$1"
    exit 1
}

node_idle() {
    [ "$(sinfo -h -N -n "$1" -o %T 2>/dev/null)" = idle ]
}

start() {
    local dir=$1 owner=${2:-}
    [ -n "$dir" ] || die "start: no folder given"
    mkdir -p "$dir"
    [ -z "$(ls -A "$dir")" ] || die "start: $dir is not empty"
    dir=$(cd "$dir" && pwd)
    chmod 700 "$dir"
    check
    mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log" "$dir/jobs"
    chmod 700 "$dir/munge"

    # What slurmd detects on this machine (NodeName from `hostname -s`, CPUs, sockets, cores,
    # threads, RealMemory), so that the node's registration agrees with the config.
    local node_line node
    node_line=$(slurmd -C | head -n 1)
    node=$(hostname -s)
    case $node_line in
    "NodeName=$node "*) ;;
    *) die "start: slurmd -C printed '$node_line', not a line for node $node" ;;
    esac

    dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$dir/munge/munge.key"

    local user ctld_port slurmd_port
    user=$(id -un)
    ctld_port=$(free_port)
    slurmd_port=$(free_port)
    [ "$ctld_port" != "$slurmd_port" ] || slurmd_port=$(free_port)
    cat >"$dir/slurm.conf" <<EOF
# Written by tests/farm/slurm.sh for a one-node test cluster; removed by its stop.
ClusterName=psi-farm-test
SlurmctldHost=$node
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
MailProg=/bin/true
SlurmctldTimeout=30
# MinJobAge stays at its default (300 s): sbatch --wait reads the exit codes of an array's tasks
# from their job records, and a task purged before its last poll is lost (with MinJobAge=4 an
# array whose task 3 exited 3 made sbatch --wait exit 0). Its polls come 2, 10, 42, 74 … s
# after submission.
SlurmdTimeout=30
$node_line State=UNKNOWN
PartitionName=farm Nodes=$node Default=YES MaxTime=60 State=UP
EOF
    export SLURM_CONF=$dir/slurm.conf

    spawn "$dir" munged munged --foreground --force \
        --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munge/munged.pid" --seed-file="$dir/munge/munged.seed" \
        --log-file="$dir/log/munged.log"
    wait_for "munged's socket" test -S "$dir/munge/munge.socket" || abort "$dir"
    spawn "$dir" slurmctld slurmctld -D -c -f "$SLURM_CONF"
    wait_for "slurmctld to answer" scontrol ping || abort "$dir"
    spawn "$dir" slurmd slurmd -D -f "$SLURM_CONF"
    wait_for "node $node to be idle" node_idle "$node" || abort "$dir"
    if [ -n "$owner" ]; then
        watch_owner "$dir" "$owner" </dev/null >>"$dir/log/watcher.out" 2>&1 &
        echo "$!" >"$dir/watcher.pid"
    fi
    echo "export SLURM_CONF=$SLURM_CONF"
}

# Whether process $2 is still the daemon this cluster started: its command line names DIR
# ($1), so a pid the system has given to another process since is left alone.
ours() {
    tr '\0' ' ' <"/proc/$2/cmdline" 2>/dev/null | grep -qF -- "$1"
}

# Stops the daemons listed in DIR/pids: TERM to each, last started first, then KILL to any
# still there after 10 s.
stop_daemons() {
    local dir=$1 name pid i alive
    [ -f "$dir/pids" ] || return 0
    tac "$dir/pids" | while read -r name pid; do
        if ours "$dir" "$pid"; then kill -TERM "$pid" 2>/dev/null || true; fi
    done
    for ((i = 0; i < 50; i++)); do
        alive=0
        while read -r name pid; do
            if ours "$dir" "$pid"; then alive=1; fi
        done <"$dir/pids"
        [ $alive -eq 1 ] || break
        sleep 0.2
    done
    while read -r name pid; do
        if ours "$dir" "$pid"; then
            echo "slurm.sh: $name ($pid) ignored TERM for 10 s; killing it" >&2
            kill -KILL "$pid" 2>/dev/null || true
        fi
    done <"$dir/pids"
    rm -f "$dir/pids"
}

# Once process $2 is gone, stops the cluster in $1 (this process becomes the stop).
watch_owner() {
    while kill -0 "$2" 2>/dev/null; do
        sleep 1
    done
    exec bash "$0" stop "$1"
}

stop() {
    local dir=$1 watcher
    [ -n "$dir" ] || die "stop: no folder given"
    [ -d "$dir" ] || return 0
    if [ -f "$dir/watcher.pid" ]; then
        watcher=$(cat "$dir/watcher.pid")
        if [ "$watcher" != "$$" ] && ours "$dir" "$watcher"; then
            kill -TERM "$watcher" 2>/dev/null || true
        fi
    fi
    if [ -f "$dir/slurm.conf" ] && [ -f "$dir/pids" ]; then
        export SLURM_CONF=$dir/slurm.conf
        # Running jobs first, so that no job step outlives its slurmd.
        if timeout 10 scancel --full --user="$(id -un)" 2>/dev/null; then
            local deadline=$((SECONDS + 20))
            while [ -n "$(timeout 5 squeue -h -o %i 2>/dev/null)" ] && [ $SECONDS -lt $deadline ]; do
                sleep 0.2
            done
        fi
    fi
    stop_daemons "$dir"
    rm -rf "$dir"
}

case ${1:-} in
check) check ;;
install) install ;;
start) start "${2:-}" "${3:-}" ;;
stop) stop "${2:-}" ;;
logs) logs "${2:-}" ;;
*) die "usage: $0 check | install | start DIR [OWNER] | stop DIR | logs DIR" ;;
esac
