#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, from Debian's packages, for tests/test_slurm.py and for
# trying the submitit_slurm launcher without a cluster.
#
#   bash tests/slurm_localhost.sh start     install (if missing) and start munge, slurmctld, slurmd
#   bash tests/slurm_localhost.sh status    sinfo / squeue
#   bash tests/slurm_localhost.sh stop      stop the daemons
#
# Needs root and Debian's package registry (apt-get install slurm-wlm munge). The node is this
# machine with its real CPU count and memory (`slurmd -C`), one partition "debug", no accounting
# (submitit then only warns that sacct is missing), process tracking without cgroups (works in
# containers). KillWait is 60 s: a requeued or preempted job gets SIGTERM and a minute to write its
# checkpoint before SIGKILL (pipelines/train.py finishes the iteration in progress, ~10 s by default).
set -euo pipefail

CONF=/etc/slurm/slurm.conf
STATE=/var/spool/slurmctld
SPOOL=/var/spool/slurmd
LOGS=/var/log/slurm

need_root() {
    if [ "$(id -u)" -ne 0 ]; then
        echo "slurm_localhost: needs root (starts system daemons)" >&2
        exit 1
    fi
}

install() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
        return
    fi
    command -v apt-get >/dev/null || { echo "slurm_localhost: no apt-get (Debian's slurm-wlm needed)" >&2; exit 1; }
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 \
        || { apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; }
}

write_conf() {
    local node
    node=$(slurmd -C | head -1 | sed "s/^NodeName=[^ ]*/NodeName=localhost/")
    mkdir -p "$(dirname "$CONF")" "$STATE" "$SPOOL" "$LOGS"
    cat >"$CONF" <<EOF
# written by tests/slurm_localhost.sh: a one-node cluster on localhost
ClusterName=localhost
SlurmctldHost=localhost
AuthType=auth/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$STATE
SlurmdSpoolDir=$SPOOL
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
JobRequeue=1
KillWait=60
MinJobAge=300
SlurmdTimeout=60
$node State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

wait_idle() {
    for _ in $(seq 60); do
        if sinfo --noheader --states=idle,mixed -o %N 2>/dev/null | grep -q localhost; then
            echo "slurm_localhost: node localhost is up"
            sinfo
            return
        fi
        sleep 1
    done
    echo "slurm_localhost: the node did not come up; logs in $LOGS" >&2
    tail -5 "$LOGS"/slurmctld.log "$LOGS"/slurmd.log >&2 || true
    exit 1
}

start() {
    need_root
    install
    write_conf
    if ! pgrep -x munged >/dev/null; then
        mkdir -p /run/munge && chown munge:munge /run/munge 2>/dev/null || true
        [ -s /etc/munge/munge.key ] || mungekey --create >/dev/null 2>&1 || /usr/sbin/create-munge-key -f
        su -s /bin/sh munge -c /usr/sbin/munged 2>/dev/null || /usr/sbin/munged --force
    fi
    # is it answering (pgrep would also see a defunct slurmctld and start none)
    scontrol ping 2>/dev/null | grep -q UP || slurmctld
    for _ in $(seq 30); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 1; done
    pgrep -x slurmd >/dev/null || slurmd -N localhost  # the node name in slurm.conf, whatever the hostname
    scontrol update nodename=localhost state=resume >/dev/null 2>&1 || true
    wait_idle
    # a cluster that lists a node but cannot run a job there would fail the tests instead of skipping
    # them: run one, and stop everything if it does not come back
    if ! timeout 120 srun --quiet -N1 -n1 true; then
        echo "slurm_localhost: a test job did not run; stopping SLURM" >&2
        stop
        exit 1
    fi
    echo "slurm_localhost: a test job ran"
}

stop() {
    need_root
    pkill -x slurmd || true
    pkill -x slurmctld || true
    pkill -x munged || true
    for _ in $(seq 30); do  # until the ports are free for a new start
        pgrep -x slurmd >/dev/null || pgrep -x slurmctld >/dev/null || pgrep -x munged >/dev/null || break
        sleep 1
    done
    echo "slurm_localhost: stopped"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) sinfo && squeue ;;
    *) echo "usage: bash tests/slurm_localhost.sh start|status|stop" >&2; exit 2 ;;
esac
