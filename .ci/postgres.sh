#!/usr/bin/env bash
# A throw-away PostgreSQL cluster for the tests that need a real server (tests/test_tuning_postgres.py).
#
#   eval "$(bash .ci/postgres.sh start)"   # exports SB3_UAV_TEST_POSTGRES_URL and SB3_UAV_TEST_POSTGRES_DIR
#   bash .ci/postgres.sh stop "$SB3_UAV_TEST_POSTGRES_DIR"
#
# `start` installs Debian's postgresql package if no server binaries are found (needs root),
# creates a cluster in a new temporary folder, serves it on a Unix socket in that folder only
# (no TCP port, nothing reachable from outside), creates the database sb3_uav_test and prints
# the export lines; everything else goes to stderr. The server refuses to run as root, so as
# root it runs as the `postgres` user the package creates. `stop` stops it and deletes the folder.
set -euo pipefail

PORT=54329
DATABASE=sb3_uav_test

find_bin() {
    local bin
    bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true)
    if [[ -n "$bin" && -x "$bin/initdb" ]]; then
        echo "$bin"
    fi
}

as_server_user() {
    if [[ "$(id -u)" == 0 ]]; then
        runuser -u postgres -- "$@"
    else
        "$@"
    fi
}

start() {
    local bin dir
    bin=$(find_bin)
    if [[ -z "$bin" ]]; then
        echo "postgres.sh: installing Debian's postgresql package" >&2
        DEBIAN_FRONTEND=noninteractive apt-get update -qq >&2
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >&2
        bin=$(find_bin)
        [[ -n "$bin" ]] || { echo "postgres.sh: no initdb after installing postgresql" >&2; exit 1; }
    fi
    dir=$(mktemp -d /tmp/sb3-uav-postgres.XXXXXX)
    if [[ "$(id -u)" == 0 ]]; then
        chown postgres:postgres "$dir"
    fi
    as_server_user "$bin/initdb" -D "$dir/data" -U postgres -A trust --no-sync >"$dir/initdb.log" 2>&1 \
        || { cat "$dir/initdb.log" >&2; exit 1; }
    # fsync off: the cluster is thrown away after the tests.
    as_server_user "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
        -o "-k $dir -p $PORT -c listen_addresses='' -c fsync=off -c max_connections=100" start >&2 \
        || { cat "$dir/server.log" >&2; exit 1; }
    as_server_user "$bin/createdb" -h "$dir" -p "$PORT" -U postgres "$DATABASE" >&2
    echo "postgres.sh: PostgreSQL $("$bin/postgres" --version | awk '{print $3}') on socket $dir" >&2
    echo "export SB3_UAV_TEST_POSTGRES_URL='postgresql+psycopg2://postgres@/$DATABASE?host=$dir&port=$PORT'"
    echo "export SB3_UAV_TEST_POSTGRES_DIR='$dir'"
}

stop() {
    local dir=${1:-}
    if [[ -z "$dir" || ! -d "$dir" ]]; then
        echo "postgres.sh: nothing to stop (no folder '$dir')" >&2
        return 0
    fi
    case "$dir" in
        /tmp/sb3-uav-postgres.*) ;;
        *) echo "postgres.sh: refusing to remove $dir (not made by postgres.sh start)" >&2; exit 1 ;;
    esac
    local bin
    bin=$(find_bin)
    if [[ -n "$bin" && -f "$dir/data/postmaster.pid" ]]; then
        as_server_user "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >&2 || true
    fi
    rm -rf "$dir"
}

case "${1:-}" in
    start) start ;;
    stop) stop "${2:-}" ;;
    *) echo "usage: $0 start | stop DIR" >&2; exit 2 ;;
esac
