#!/bin/sh
# A throwaway PostgreSQL 15 cluster for tests, in a directory of its own, reachable only through
# a Unix socket in that directory (no TCP listener, nothing on the machine's ports). Trust
# authentication: it is for tests on this machine, never for data.
#
#   scripts/test-postgres.sh start DIR   initdb (first time) + pg_ctl start + an empty database
#                                        idmatd; prints the URL (IDMAT_PG_DURABLE=1: with fsync)
#   scripts/test-postgres.sh env DIR     prints `export IDMATD_DATABASE=...` for a running cluster
#   scripts/test-postgres.sh stop DIR    stops it; does nothing when it is not running
#   scripts/test-postgres.sh pause DIR   stops the server of a started cluster, keeping its data
#   scripts/test-postgres.sh resume DIR  starts it again with the same databases (a restart of
#                                        the server under a running idmatd, for tests)
#
# Installs `postgresql libpq-dev` when missing. The server may not run as root: as root, the
# cluster belongs to the `postgres` account that Debian's package creates. DIR is created when
# missing. The cluster (data/ and the socket) lives in DIR, or, when that account cannot reach
# DIR (a parent like /root is not o+x) or DIR is too long for a socket path, in a directory
# /tmp/idmat-pg.XXXXXX that DIR/cluster-dir names and `stop` removes. `start` on a running
# cluster only prints the URL again.
set -eu

usage() {
  echo "usage: $0 start|stop|env|pause|resume DIR" >&2
  exit 2
}
[ $# -eq 2 ] || usage
cmd=$1
mkdir -p "$2"
DIR=$(cd "$2" && pwd)
# Where the cluster is (see above): DIR unless DIR/cluster-dir says otherwise.
PGD=$DIR
[ -f "$DIR/cluster-dir" ] && PGD=$(cat "$DIR/cluster-dir")
DATA=$PGD/data
LOG=$PGD/postgres.log
DBNAME=idmatd
DBUSER=idmatd

pg_bin() {
  for d in /usr/lib/postgresql/15/bin /usr/lib/postgresql/*/bin; do
    [ -x "$d/pg_ctl" ] && { echo "$d"; return 0; }
  done
  return 1
}


# Runs a command as the cluster's owner: ourselves, or `postgres` when we are root.
as_owner() {
  if [ "$(id -u)" -eq 0 ]; then
    runuser -u postgres -- "$@"
  else
    "$@"
  fi
}

url() {
  # libpq's URI form with the socket directory as host (percent-encoded by being a query value
  # it need not be, as long as the path holds no '&' or '#').
  echo "postgresql:///$DBNAME?host=$PGD&user=$DBUSER"
}

running() {
  [ -f "$DATA/postmaster.pid" ] && as_owner "$BIN/pg_ctl" -D "$DATA" status >/dev/null 2>&1
}

# Also kept in DIR/env for programs (the tests).
print_env() {
  echo "export IDMATD_DATABASE='$(url)'" >"$DIR/env"
  cat "$DIR/env"
}

# No TCP, the socket beside data/, fsync off (a test cluster: speed over durability), small
# memory. IDMAT_PG_DURABLE=1 keeps PostgreSQL's durable defaults (fsync, synchronous commit,
# full page writes), for benchmarks that compare with SQLite's synchronous=FULL.
server_start() {
  # Connections: a daemon keeps up to --threads * 2 + --max-writes of them (36 in the tests), and
  # the HTTP suite on PostgreSQL runs two programs at once, some with two daemons.
  opts="-c listen_addresses= -c unix_socket_directories=$PGD -c shared_buffers=32MB"
  opts="$opts -c max_connections=300"
  if [ "${IDMAT_PG_DURABLE:-0}" != 1 ]; then
    opts="$opts -c fsync=off -c synchronous_commit=off -c full_page_writes=off"
  fi
  if ! as_owner "$BIN/pg_ctl" -D "$DATA" -l "$LOG" -o "$opts" -w -t 30 start >/dev/null; then
    echo "test-postgres: the server did not start; its log:" >&2
    cat "$LOG" >&2 || true
    exit 1
  fi
}

case "$cmd" in
pause)
  BIN=$(pg_bin) || exit 1
  running || { echo "test-postgres: no cluster running in $DIR" >&2; exit 1; }
  as_owner "$BIN/pg_ctl" -D "$DATA" -m fast -w -t 30 stop >/dev/null
  ;;
resume)
  BIN=$(pg_bin) || exit 1
  [ -f "$DATA/PG_VERSION" ] || { echo "test-postgres: no cluster in $DIR" >&2; exit 1; }
  running || server_start
  ;;
start)
  "$(dirname "$0")/install-deps.sh" --pg >&2
  BIN=$(pg_bin) || { echo "test-postgres: no pg_ctl under /usr/lib/postgresql" >&2; exit 1; }
  reachable=true
  if [ "$(id -u)" -eq 0 ] && [ "$PGD" = "$DIR" ]; then
    chown postgres "$DIR"
    runuser -u postgres -- test -w "$DIR" || reachable=false
  fi
  if [ "$PGD" = "$DIR" ] && { [ ${#DIR} -gt 90 ] || [ $reachable = false ]; }; then
    PGD=$(mktemp -d /tmp/idmat-pg.XXXXXX)
    [ "$(id -u)" -eq 0 ] && chown postgres "$PGD"
    echo "$PGD" >"$DIR/cluster-dir"
    DATA=$PGD/data
    LOG=$PGD/postgres.log
  fi
  if running; then
    print_env
    exit 0
  fi
  if [ ! -f "$DATA/PG_VERSION" ]; then
    rm -rf "$DATA"
    as_owner "$BIN/initdb" -D "$DATA" -U "$DBUSER" --auth=trust -E UTF8 --locale=C.UTF-8 \
      >"$PGD/initdb.log" 2>&1 || { cat "$PGD/initdb.log" >&2; exit 1; }
  fi
  server_start
  # Every start that started the server hands out an empty database (the cluster itself is
  # kept between starts: initdb is most of the start-up time).
  as_owner env PGOPTIONS="-c client_min_messages=warning" "$BIN/dropdb" -h "$PGD" -U "$DBUSER" \
    --if-exists "$DBNAME"
  as_owner "$BIN/createdb" -h "$PGD" -U "$DBUSER" "$DBNAME"
  print_env
  ;;
env)
  BIN=$(pg_bin) || exit 1
  running || { echo "test-postgres: no cluster running in $DIR" >&2; exit 1; }
  print_env
  ;;
stop)
  BIN=$(pg_bin) || exit 0
  if running; then
    as_owner "$BIN/pg_ctl" -D "$DATA" -m fast -w -t 30 stop >/dev/null ||
      as_owner "$BIN/pg_ctl" -D "$DATA" -m immediate -w stop >/dev/null || true
  fi
  rm -f "$DIR/env"
  if [ -f "$DIR/cluster-dir" ]; then
    case "$PGD" in /tmp/idmat-pg.*) rm -rf "$PGD" ;; esac
    rm -f "$DIR/cluster-dir"
  fi
  ;;
*) usage ;;
esac
