#!/bin/sh
# write_bench: single-entity PUTs (each its own durable write) and GETs of idmatd with wrk, at 8
# and 32 connections, for this build and (BEFORE=path) another idmatd in the same run, e.g. one
# built from main without group commit; next to them the floor a user gets from SQLite alone:
# the sqlite3 shell writing one row per transaction in WAL with synchronous=FULL, as idmatd
# stores. Requests/s, latency p50/p99, non-2xx answers and, from /metrics, the writes per
# commit. See README.md.
#
# usage: bench/write_bench.sh [IDMATD]    (default: build/server/idmatd)
# env:   BEFORE=/work/main/build/server/idmatd (an idmatd to compare with; unset: none)
#        DURATION=10 (s per wrk run) WRK_THREADS=2 CONNS="8 32" NAMES=500 (materials each
#        wrk thread writes in turn) SRV_THREADS=$(nproc) WORK=/tmp/idmat-write-bench
#        ROWS=2000 (transactions of the sqlite3 run)
set -eu

IDMATD=${1:-build/server/idmatd}
BEFORE=${BEFORE:-}
DURATION=${DURATION:-10}
WRK_THREADS=${WRK_THREADS:-2}
CONNS=${CONNS:-8 32}
NAMES=${NAMES:-500}
SRV_THREADS=${SRV_THREADS:-$(nproc)}
WORK=${WORK:-/tmp/idmat-write-bench}
ROWS=${ROWS:-2000}

die() {
    echo "write_bench: $*" >&2
    exit 1
}
if ! command -v wrk >/dev/null; then
    echo "installing wrk ..." >&2
    if [ "$(id -u)" -eq 0 ]; then apt-get install -y wrk >&2; else sudo apt-get install -y wrk >&2; fi
fi
for tool in wrk curl sqlite3; do
    command -v "$tool" >/dev/null || die "$tool is needed: apt-get install -y wrk curl sqlite3"
done
abspath() { echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
[ -x "$IDMATD" ] || die "no idmatd at $IDMATD (build first, or pass its path)"
IDMATD=$(abspath "$IDMATD")
if [ -n "$BEFORE" ]; then
    [ -x "$BEFORE" ] || die "no idmatd at BEFORE=$BEFORE"
    BEFORE=$(abspath "$BEFORE")
fi
mkdir -p "$WORK"

# shellcheck source=bench/idmatd.sh
. "$(dirname "$0")/idmatd.sh"
cleanup() {
    [ -n "$IDMATD_PID" ] && kill "$IDMATD_PID" 2>/dev/null && wait "$IDMATD_PID" 2>/dev/null
    IDMATD_PID=
}
trap cleanup EXIT INT TERM

# start BINARY: idmatd on a fresh data directory with project "bench" and material "Read".
start() {
    idmatd_start "$1" --threads "$SRV_THREADS"
    curl -sf -X POST -H "Authorization: Bearer $TOKEN" -H 'Content-Type: application/json' \
        -d '{"Name":"bench","Visibility":"public"}' "$URL/v1/projects" >/dev/null ||
        die "cannot create the project"
    curl -sf -X PUT -H "Authorization: Bearer $TOKEN" -H 'Content-Type: application/json' \
        -d '{"Diffuse":{"Red":0.5,"Green":0.5,"Blue":0.5}}' \
        "$URL/v1/projects/bench/materials/Read" >/dev/null || die "cannot store a material"
}
metric() {
    curl -sf -H "Authorization: Bearer $TOKEN" "$URL/metrics" | awk -v m="$1" '$1 == m { print $2 }'
}

# Each wrk thread PUTs materials W<thread>_0 .. W<thread>_<NAMES-1> in turn (created, then
# replaced), unconditionally: every request is one durable write.
cat >"$WORK/put.lua" <<EOF
local threads = 0
function setup(thread)
    thread:set("id", threads)
    threads = threads + 1
end
local n = 0
local headers = { ["Authorization"] = "Bearer " .. os.getenv("TOKEN"),
                  ["Content-Type"] = "application/json" }
request = function()
    n = n + 1
    local body = string.format('{"Diffuse":{"Red":%.3f,"Green":0.5,"Blue":0.5}}', (n % 997) / 996)
    return wrk.format("PUT", string.format("/v1/projects/bench/materials/W%d_%d", id, n % $NAMES),
                      headers, body)
end
EOF

RESULTS=$WORK/results.txt
: >"$RESULTS"
# run LABEL BUILD CONNS [wrk args...]: one wrk run; a line of figures into $RESULTS.
run() {
    label=$1 build=$2 conns=$3
    shift 3
    c0=$(metric idmatd_db_commits_total)
    w0=$(metric idmatd_db_committed_writes_total)
    TOKEN=$TOKEN wrk -t"$WRK_THREADS" -c"$conns" -d"${DURATION}s" --latency "$@" >"$WORK/wrk.out" 2>&1 ||
        die "wrk failed: $(cat "$WORK/wrk.out")"
    c1=$(metric idmatd_db_commits_total)
    w1=$(metric idmatd_db_committed_writes_total)
    per=-
    if [ -n "$c0" ] && [ -n "$c1" ] && [ "$c1" -gt "$c0" ]; then
        per=$(echo "$c0 $c1 $w0 $w1" | awk '{ printf "%.1f", ($4 - $3) / ($2 - $1) }')
    fi
    awk -v label="$label" -v build="$build" -v conns="$conns" -v per="$per" '
        $1 == "50%" { p50 = $2 }
        $1 == "99%" { p99 = $2 }
        $1 == "Requests/sec:" { rps = $2 }
        /Non-2xx/ { bad = $NF }
        /Socket errors/ { errs = $0 }
        END { if (bad != "" || errs != "") { print "BAD " build " " label ": " bad " non-2xx " errs > "/dev/stderr"; exit 1 }
              printf "%s|%s|%s|%s|%s|%s|%s\n", label, build, conns, rps, p50, p99, per }' \
        "$WORK/wrk.out" >>"$RESULTS" || die "errors in the $build run of $label (see $WORK/wrk.out)"
}

bench() {
    build=$1 binary=$2
    start "$binary"
    for c in $CONNS; do
        echo "$build: PUT, $c connections ..." >&2
        run "PUT material" "$build" "$c" -s "$WORK/put.lua" "$URL"
        echo "$build: GET, $c connections ..." >&2
        run "GET material" "$build" "$c" "$URL/v1/projects/bench/materials/Read"
    done
    idmatd_stop
}
[ -n "$BEFORE" ] && bench before "$BEFORE"
bench after "$IDMATD"

# The floor without idmatd: one INSERT per transaction, WAL, synchronous=FULL, one connection.
echo "sqlite3: $ROWS transactions ..." >&2
rm -f "$WORK/floor.db" "$WORK/floor.db-wal" "$WORK/floor.db-shm"
{
    echo "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;"
    echo "CREATE TABLE t (id INTEGER PRIMARY KEY, doc TEXT);"
    i=0
    while [ "$i" -lt "$ROWS" ]; do
        echo "INSERT INTO t (doc) VALUES ('{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}');"
        i=$((i + 1))
    done
} >"$WORK/floor.sql"
s=$(date +%s.%N)
sqlite3 "$WORK/floor.db" <"$WORK/floor.sql" >/dev/null
e=$(date +%s.%N)
FLOOR=$(echo "$s $e" | awk -v n="$ROWS" '{ printf "%.0f", n / ($2 - $1) }')

echo
echo "idmatd $("$IDMATD" version) ($IDMATD)${BEFORE:+, before: $BEFORE}; --threads $SRV_THREADS;" \
    "$(wrk -v 2>&1 | head -n 1 | cut -d' ' -f1-2) -t$WRK_THREADS -d${DURATION}s; $(nproc) CPUs;" \
    "sqlite3 $(sqlite3 -version | cut -d' ' -f1)"
echo
awk -F'|' '
    BEGIN { printf "%-14s %-7s %6s %10s %9s %9s %14s\n", "case", "build", "conns", "req/s",
            "lat p50", "lat p99", "writes/commit" }
    { printf "%-14s %-7s %6s %10s %9s %9s %14s\n", $1, $2, $3, $4, $5, $6, $7 }' "$RESULTS"
echo
echo "sqlite3 shell, one INSERT per transaction (WAL, synchronous=FULL): $FLOOR transactions/s"
