#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for the cluster tests (tests/test_cluster*.py) and
# for trying `hydra/launcher=submitit_slurm` by hand. Debian's real slurm-wlm and munge:
# slurmctld and slurmd on 127.0.0.1, one partition `debug` with this machine's CPUs (at most 2),
# proctrack/linuxproc, no cgroups, and job accounting through slurmdbd on a MariaDB server of
# its own (submitit asks `sacct` for the state of its jobs: without accounting, a cancelled job
# is never seen to end and the sweep waits for it forever).
#
#   tools/slurm-local.sh install      apt-get install slurm-wlm slurmdbd munge mariadb-server
#                                     if one is missing (root)
#   tools/slurm-local.sh start DIR    write DIR/slurm.conf and DIR/slurmdbd.conf, start munged,
#                                     mariadbd, slurmdbd, slurmctld and slurmd, wait until `sinfo`
#                                     shows the node idle; prints `export SLURM_CONF=DIR/slurm.conf`
#   tools/slurm-local.sh stop DIR     cancel every job, stop the five daemons by the PIDs in
#                                     DIR/*.pid, wait until each is gone
#
# Everything (munge key and socket, database, state, logs, PID files) lives in DIR; nothing under
# /etc is changed and no system service is started. Ports are chosen free at start. Runs as root
# (slurmd starts each job as its owner).
set -euo pipefail

die() { echo "slurm-local: $*" >&2; exit 1; }

need_root() { [ "$(id -u)" = 0 ] || die "must run as root (slurmd starts jobs as their owner)"; }

install_packages() {
    local missing=""
    for c in slurmctld slurmd sbatch munged slurmdbd mariadbd; do command -v "$c" >/dev/null || missing=1; done
    [ -z "$missing" ] && return 0
    need_root
    command -v apt-get >/dev/null || die "slurm-wlm/slurmdbd/munge/mariadb-server are missing and there is no apt-get"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm slurmdbd munge mariadb-server >/dev/null
}

free_port() {
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()'
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start_mariadb() {
    local d="$1" port="$2"
    alive "$d/mariadbd.pid" && return 0
    if [ ! -d "$d/mysql/mysql" ]; then
        mariadb-install-db --no-defaults --datadir="$d/mysql" --user=root \
            --auth-root-authentication-method=normal --skip-test-db >"$d/log/mariadb-install.log" 2>&1 \
            || die "mariadb-install-db failed (see $d/log/mariadb-install.log)"
    fi
    rm -f "$d/mysql.sock"
    setsid mariadbd --no-defaults --datadir="$d/mysql" --socket="$d/mysql.sock" --port="$port" \
        --bind-address=127.0.0.1 --pid-file="$d/mariadbd.pid" --user=root --skip-name-resolve \
        --log-error="$d/log/mariadbd.log" </dev/null >/dev/null 2>&1 &
    for _ in $(seq 240); do [ -S "$d/mysql.sock" ] && [ -s "$d/mariadbd.pid" ] && break; sleep 0.5; done
    [ -S "$d/mysql.sock" ] || die "mariadbd did not start (see $d/log/mariadbd.log)"
    mariadb --no-defaults -S "$d/mysql.sock" -u root -e \
        "CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
         GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; FLUSH PRIVILEGES;" \
        || die "could not create the database user for slurmdbd"
}

start() {
    local d="$1"
    need_root
    install_packages
    mkdir -p "$d"
    d="$(cd "$d" && pwd)"
    mkdir -p "$d/state" "$d/spool" "$d/log" "$d/munge"
    chmod 700 "$d/munge"
    local node cpus mem ctld_port slurmd_port dbd_port db_port
    node="$(hostname -s)"
    cpus="$(nproc)"; [ "$cpus" -gt 2 ] && cpus=2
    mem="$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)"   # half the RAM, in MB
    ctld_port="$(free_port)"; slurmd_port="$(free_port)"; dbd_port="$(free_port)"; db_port="$(free_port)"
    export SLURM_CONF="$d/slurm.conf"

    # munge: a key and a socket of its own (a system munged, if any, is not touched)
    [ -f "$d/munge/munge.key" ] || { dd if=/dev/urandom of="$d/munge/munge.key" bs=1024 count=1 status=none; }
    chmod 400 "$d/munge/munge.key"
    if ! alive "$d/munged.pid"; then
        munged --key-file="$d/munge/munge.key" --socket="$d/munge/munge.socket" --pid-file="$d/munged.pid" \
            --log-file="$d/log/munged.log" --seed-file="$d/munge/munge.seed" --force
    fi
    for _ in $(seq 50); do [ -S "$d/munge/munge.socket" ] && break; sleep 0.2; done
    [ -S "$d/munge/munge.socket" ] || die "munged did not start (see $d/log/munged.log)"

    start_mariadb "$d" "$db_port"
    db_port="$(mariadb --no-defaults -S "$d/mysql.sock" -u root -N -e 'SELECT @@port')"

    cat >"$d/slurm.conf" <<EOF
# written by tools/slurm-local.sh: a one-node cluster on 127.0.0.1
ClusterName=tbexp-local
SlurmctldHost=${node}(127.0.0.1)
SlurmctldPort=${ctld_port}
SlurmdPort=${slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=${d}/munge/munge.socket
CredType=cred/munge
StateSaveLocation=${d}/state
SlurmdSpoolDir=${d}/spool
SlurmctldPidFile=${d}/slurmctld.pid
SlurmdPidFile=${d}/slurmd.pid
SlurmctldLogFile=${d}/log/slurmctld.log
SlurmdLogFile=${d}/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
AccountingStoragePort=${dbd_port}
# the munge socket for the connections to slurmdbd (AuthInfo only serves those within the cluster)
AccountingStoragePass=${d}/munge/munge.socket
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
KillWait=5
MinJobAge=300
NodeName=${node} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${mem} State=UNKNOWN
PartitionName=debug Nodes=${node} Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
    # slurmdbd reads slurmdbd.conf from the directory of $SLURM_CONF
    cat >"$d/slurmdbd.conf" <<EOF
# written by tools/slurm-local.sh
AuthType=auth/munge
AuthInfo=socket=${d}/munge/munge.socket
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort=${dbd_port}
SlurmUser=root
PidFile=${d}/slurmdbd.pid
LogFile=${d}/log/slurmdbd.log
DebugLevel=info
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=${db_port}
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
EOF
    chmod 600 "$d/slurmdbd.conf"
    alive "$d/slurmdbd.pid" || slurmdbd
    local ok=""
    for _ in $(seq 120); do
        if sacctmgr -n list cluster format=cluster >/dev/null 2>&1; then ok=1; break; fi
        sleep 0.5
    done
    [ -n "$ok" ] || die "slurmdbd does not answer after 60 s (see $d/log/slurmdbd.log)"
    sacctmgr -n -P list cluster format=cluster | grep -qx tbexp-local \
        || sacctmgr -i add cluster tbexp-local >/dev/null || die "sacctmgr add cluster failed"

    alive "$d/slurmctld.pid" || slurmctld -i
    alive "$d/slurmd.pid" || slurmd -N "$node"
    local state=""
    for _ in $(seq 120); do
        state="$(sinfo -h -N -o '%t' 2>/dev/null | head -1 || true)"
        [ "$state" = idle ] && break
        sleep 0.5
    done
    [ "$state" = idle ] || die "node not idle after 60 s (sinfo: '${state}'; see $d/log/slurmctld.log, $d/log/slurmd.log)"
    echo "export SLURM_CONF=$d/slurm.conf"
}

stop() {
    local d="$1"
    [ -d "$d" ] || die "no such directory: $d"
    d="$(cd "$d" && pwd)"
    export SLURM_CONF="$d/slurm.conf"
    if [ -f "$d/slurm.conf" ] && alive "$d/slurmctld.pid"; then
        scancel --full --quiet --partition=debug 2>/dev/null || true
        # slurmd kills each job's process tree (proctrack/linuxproc) before it reports the job gone
        for _ in $(seq 60); do
            [ -z "$(squeue -h 2>/dev/null)" ] && break
            sleep 0.5
        done
    fi
    local f pid
    for f in slurmd slurmctld slurmdbd mariadbd munged; do
        alive "$d/$f.pid" || continue
        pid="$(cat "$d/$f.pid")"
        kill -TERM "$pid" 2>/dev/null || true
        for _ in $(seq 80); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
        if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
        rm -f "$d/$f.pid"
    done
}

case "${1:-}" in
    install) install_packages ;;
    start) [ -n "${2:-}" ] || die "usage: $0 start DIR"; start "$2" ;;
    stop) [ -n "${2:-}" ] || die "usage: $0 stop DIR"; stop "$2" ;;
    *) die "usage: $0 install | start DIR | stop DIR" ;;
esac
