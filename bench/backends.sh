#!/bin/sh
# backends: the same read and write benchmarks on SQLite + local blobs and on PostgreSQL + S3,
# in one run: cached derivative hits, GET material, PUT material, PUT index (wrk) and uploads
# (upload_bench). Starts a PostgreSQL 15 cluster and a Ceph RGW with the project's scripts
# (scripts/test-postgres.sh, scripts/test-s3.sh) and stops them afterwards. Prints requests/s,
# wrk's p50/p99, the CPU time per request of idmatd, of the PostgreSQL server and of the Ceph
# daemons, and the ratio PostgreSQL+S3 / SQLite+local of requests/s. See README.md.
#
# usage: bench/backends.sh [BUILD_DIR]    (default: build; needs server/idmatd and
#                                          bench/upload_bench in it)
# env:   DURATION=10 (s per wrk run) WRK_THREADS=2 CONNS=16 SRV_THREADS=$(nproc) NAMES=500
#        INDEX_MATERIALS=100 (materials of the PUT index document) INDEX_CONNS=4 (connections of
#        the PUT index run: whole-project replacements come from few clients) BACKENDS="local
#        sqlite+s3 pg+s3" (sqlite+s3: SQLite with the blobs in S3, which tells the object store's
#        share from the database's) ROUNDS=2 (each case on each backend in turn, this many
#        times; the table shows each one's best round) UPLOADS_1K=64 UPLOADS_4K=8
#        UPLOAD_CONNS=2 PG_DURABLE=1 (PostgreSQL with fsync and synchronous commit, as SQLite's
#        synchronous=FULL; 0: the test cluster's fsync=off) WORK=/tmp/idmat-backends-bench
set -eu

ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-$ROOT/build}
DURATION=${DURATION:-10}
WRK_THREADS=${WRK_THREADS:-2}
CONNS=${CONNS:-16}
SRV_THREADS=${SRV_THREADS:-$(nproc)}
NAMES=${NAMES:-500}
INDEX_CONNS=${INDEX_CONNS:-4}
BACKENDS=${BACKENDS:-local sqlite+s3 pg+s3}
ROUNDS=${ROUNDS:-2}
INDEX_MATERIALS=${INDEX_MATERIALS:-100}
UPLOADS_1K=${UPLOADS_1K:-64}
UPLOADS_4K=${UPLOADS_4K:-8}
UPLOAD_CONNS=${UPLOAD_CONNS:-2}
PG_DURABLE=${PG_DURABLE:-1}
WORK=${WORK:-/tmp/idmat-backends-bench}

die() {
    echo "backends: $*" >&2
    exit 1
}
if ! command -v wrk >/dev/null; then
    echo "installing wrk ..." >&2
    if [ "$(id -u)" -eq 0 ]; then apt-get install -y wrk >&2; else sudo apt-get install -y wrk >&2; fi
fi
for tool in wrk curl python3; do
    command -v "$tool" >/dev/null || die "$tool is needed: apt-get install -y wrk curl python3"
done
BUILD=$(cd "$BUILD" && pwd)
IDMATD=$BUILD/server/idmatd
UPLOAD_BENCH=$BUILD/bench/upload_bench
[ -x "$IDMATD" ] || die "no idmatd at $IDMATD (build first, or pass the build directory)"
[ -x "$UPLOAD_BENCH" ] || die "no upload_bench at $UPLOAD_BENCH"
mkdir -p "$WORK"

# shellcheck source=bench/idmatd.sh
. "$(dirname "$0")/idmatd.sh"
cleanup() {
    for f in "$WORK"/*/server; do
        [ -f "$f" ] || continue
        read -r _ _ pid _ <"$f"
        kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
        rm -f "$f"
    done
    IDMATD_PID=
    "$ROOT/scripts/test-s3.sh" stop "$WORK/s3" >/dev/null 2>&1 || true
    "$ROOT/scripts/test-postgres.sh" stop "$WORK/pg" >/dev/null 2>&1 || true
}
trap cleanup EXIT INT TERM

# --- the engines ----------------------------------------------------------------------------
echo "starting PostgreSQL and the Ceph RGW ..." >&2
"$ROOT/scripts/test-postgres.sh" stop "$WORK/pg" >/dev/null 2>&1 || true
rm -rf "$WORK/pg" # a fresh cluster, started with the settings of this run
IDMAT_PG_DURABLE=$PG_DURABLE "$ROOT/scripts/test-postgres.sh" start "$WORK/pg" >/dev/null
"$ROOT/scripts/test-s3.sh" start "$WORK/s3" >/dev/null
# Their settings, for the pg+s3 run only: idmatd reads IDMATD_DATABASE and IDMATD_BLOBS from the
# environment too, so they stay out of it (the local run must not see them).
unset IDMATD_DATABASE IDMATD_BLOBS
DATABASE=$(. "$WORK/pg/env" && echo "$IDMATD_DATABASE")
BLOBS=$(. "$WORK/s3/env" && echo "$IDMATD_BLOBS")
PGD=$WORK/pg
[ -f "$WORK/pg/cluster-dir" ] && PGD=$(cat "$WORK/pg/cluster-dir")
PG_PID=$(head -n 1 "$PGD/data/postmaster.pid")
S3_PIDS=$(cat "$WORK"/s3/pids/*.pid | tr '\n' ' ')

# CPU clock ticks (user + system) of the PIDs given, their threads included; with -c, of their
# children too: the live ones, and those already reaped (cutime + cstime), as PostgreSQL's
# backends, one per connection.
ticks() {
    kids=false
    [ "$1" = -c ] && { kids=true; shift; }
    for p in "$@"; do
        cat "/proc/$p/stat"
        if $kids; then
            for k in $(cat "/proc/$p/task/$p/children" 2>/dev/null); do
                sed 's/$/ kid/' "/proc/$k/stat" 2>/dev/null
            done
        fi
    done | awk -v kids=$kids '{ sub(/.*\) /, ""); t += $12 + $13
        if (kids == "true" && $NF != "kid") t += $14 + $15 } END { print t + 0 }'
}
HZ=$(getconf CLK_TCK)

# --- the inputs -----------------------------------------------------------------------------
# A 2048 x 2048 PNG master (gradients, a diagonal pattern, noise), made once: its
# diffuse_std.jpg (1024) is the derivative asked for.
MASTER=$WORK/master-2048.png
if [ ! -s "$MASTER" ]; then
    echo "making $MASTER ..." >&2
    python3 - "$MASTER" <<'EOF'
import os, random, struct, sys, zlib
W = H = 2048
random.seed(7)
noise = os.urandom(W * 3 + 4096)
base = bytes((x * 255 // W if c == 0 else (x * 7) & 255 if c == 1 else 128)
             for x in range(W) for c in range(3))
mask = int.from_bytes(bytes([0x0f]) * (W * 3), "big")
raw = bytearray()
for y in range(H):
    shift = bytes((v + y // 8) & 255 for v in range(256))
    row = base.translate(shift)
    o = random.randrange(4096)
    n = int.from_bytes(noise[o:o + W * 3], "big") & mask
    row = (int.from_bytes(row, "big") ^ n).to_bytes(W * 3, "big")
    raw += b"\0" + row
def chunk(t, d):
    return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(bytes(raw), 6)) + chunk(b"IEND", b"")
open(sys.argv[1], "wb").write(png)
EOF
fi

# The PUT index documents: INDEX_MATERIALS materials on 8 textures and 4 mappings, in two
# versions that differ in every material's colour, sent in turn: every PUT changes them all.
for v in 0 1; do
    awk -v n="$INDEX_MATERIALS" -v v="$v" 'BEGIN {
        printf "{\"Version\":\"1.2\",\"Mappings\":["
        for (i = 0; i < 4; i++) printf "%s{\"Name\":\"Map%d\",\"ScaleS\":%d}", i ? "," : "", i, i + 1
        printf "],\"Textures\":["
        for (i = 0; i < 8; i++)
            printf "%s{\"Name\":\"Tex%d\",\"Mapping\":\"Map%d\",\"StdEdge\":1024}", i ? "," : "", i, i % 4
        printf "],\"Materials\":["
        for (i = 0; i < n; i++)
            printf "%s{\"Name\":\"Mat%05d\",\"Diffuse\":{\"Red\":%.3f,\"Green\":0.5,\"Blue\":%.1f}," \
                "\"Shininess\":%d,\"DiffuseMap\":\"Tex%d\",\"NormalMap\":\"Tex%d\",\"Mapping\":" \
                "\"Map%d\",\"Size\":{\"Width\":0.5,\"Height\":0.5}}", i ? "," : "", i,
                (i % 97) / 96, v, 1 + i % 64, i % 8, (i + 1) % 8, i % 4
        print "]}" }' >"$WORK/index$v.json"
done

cat >"$WORK/put.lua" <<EOF
-- write_bench.sh's PUT material: each thread PUTs W<thread>_0 .. W<thread>_<NAMES-1> in turn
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
cat >"$WORK/index.lua" <<EOF
-- PUT index: the two versions of the document in turn, to project idx<thread>
local threads = 0
function setup(thread)
    thread:set("id", threads)
    threads = threads + 1
end
local function slurp(path)
    local f = assert(io.open(path, "rb"))
    local s = f:read("*a")
    f:close()
    return s
end
local docs = { slurp("$WORK/index0.json"), slurp("$WORK/index1.json") }
local n = 0
local headers = { ["Authorization"] = "Bearer " .. os.getenv("TOKEN"),
                  ["Content-Type"] = "application/json" }
request = function()
    n = n + 1
    return wrk.format("PUT", string.format("/v1/projects/idx%d/index", id), headers, docs[n % 2 + 1])
end
EOF

# --- one backend ----------------------------------------------------------------------------
api() {
    curl -sf -o /dev/null -X "$1" -H "Authorization: Bearer $TOKEN" \
        -H 'Content-Type: application/json' -d "$3" "$URL$2" || die "$1 $2 failed"
}
RESULTS=$WORK/results.txt
: >"$RESULTS"

# measure_start; measure_end LABEL BACKEND REQUESTS RPS P50 P99 [IDMATD_TICKS]: the CPU ticks of
# idmatd (unless given) and of the engines around a run, a line of figures into $RESULTS.
measure_start() {
    t_idmatd=$(ticks "$IDMATD_PID")
    t_pg=$(ticks -c "$PG_PID")
    # shellcheck disable=SC2086
    t_s3=$(ticks $S3_PIDS)
}
measure_end() {
    i=${7:-$(($(ticks "$IDMATD_PID") - t_idmatd))}
    p=$(ticks -c "$PG_PID")
    # shellcheck disable=SC2086
    s=$(ticks $S3_PIDS)
    echo "$1|$2|$3|$4|$5|$6|$i|$((p - t_pg))|$((s - t_s3))" >>"$RESULTS"
}

# wrk_run LABEL BACKEND CONNS [wrk args...]
wrk_run() {
    label=$1 backend=$2 conns=$3
    shift 3
    echo "$backend: $label ..." >&2
    measure_start
    TOKEN=$TOKEN wrk -t"$WRK_THREADS" -c"$conns" -d"${DURATION}s" --timeout 60s --latency "$@" \
        >"$WORK/wrk.out" 2>&1 ||
        die "wrk failed: $(cat "$WORK/wrk.out")"
    figures=$(awk '
        $1 == "50%" { p50 = $2 }
        $1 == "99%" { p99 = $2 }
        $2 == "requests" && $3 == "in" { n = $1 }
        $1 == "Requests/sec:" { rps = $2 }
        /Non-2xx/ { bad = $NF }
        /Socket errors/ { errs = $0 }
        END { if (bad != "" || errs != "") { print "BAD: " bad " non-2xx " errs > "/dev/stderr"; exit 1 }
              printf "%s|%s|%s|%s\n", n, rps, p50, p99 }' "$WORK/wrk.out") ||
        die "errors in the $backend run of $label (see $WORK/wrk.out)"
    IFS='|' read -r n rps p50 p99 <<EOF
$figures
EOF
    measure_end "$label" "$backend" "$n" "$rps" "$p50" "$p99"
}

# upload_run LABEL BACKEND --images-1k N --images-4k M: one upload_bench run against our server;
# idmatd's CPU as upload_bench measures it (the uploads alone), the engines' around the run.
upload_run() {
    label=$1 backend=$2
    shift 2
    echo "$backend: $label ..." >&2
    measure_start
    "$UPLOAD_BENCH" --url "$URL" --token "$TOKEN" --server-pid "$IDMATD_PID" \
        --connections "$UPLOAD_CONNS" "$@" >"$WORK/upload.out" 2>&1 ||
        die "upload_bench failed: $(tail -n 5 "$WORK/upload.out")"
    figures=$(awk -v hz="$HZ" '
        $1 == "upload" { n = $5; rps = $(NF - 1) }
        $1 == "server" && $2 == "CPU" { cpu = $3 }
        END { printf "%s|%s|%.0f\n", n, rps, cpu * hz }' "$WORK/upload.out")
    IFS='|' read -r n rps cpu <<EOF
$figures
EOF
    measure_end "$label" "$backend" "$n" "$rps" - - "$cpu"
}

# start_backend NAME [idmatd args...]: an idmatd of its own (data directory $WORK/NAME) with the
# bench project, the material Read, the texture Hit with its master and its derivative made,
# and the projects idx0.. of PUT index; its URL, token and pid kept in $WORK/NAME/server.
start_backend() {
    backend=$1
    shift
    top=$WORK
    WORK=$top/$(echo "$backend" | tr -c 'A-Za-z0-9\n' -)
    mkdir -p "$WORK"
    idmatd_start "$IDMATD" --threads "$SRV_THREADS" "$@"
    dir=$WORK
    WORK=$top
    echo "$URL $TOKEN $IDMATD_PID $dir" >"$dir/server"
    api POST /v1/projects '{"Name":"bench","Visibility":"public"}'
    api PUT /v1/projects/bench/materials/Read '{"Diffuse":{"Red":0.5,"Green":0.5,"Blue":0.5}}'
    api PUT /v1/projects/bench/textures/Hit '{"PatchSize":{"Width":0.5,"Height":0.5}}'
    curl -sf -o /dev/null -T "$MASTER" -H "Authorization: Bearer $TOKEN" \
        "$URL/v1/projects/bench/textures/Hit/images/diffuse_high.png" || die "cannot upload the master"
    t=0
    while [ "$t" -lt "$WRK_THREADS" ]; do
        api POST /v1/projects "{\"Name\":\"idx$t\",\"Visibility\":\"private\"}"
        t=$((t + 1))
    done
    # the derivative is made by the first GET and served from the cache afterwards
    curl -sf -o "$dir/std.jpg" "$URL$HIT" || die "the derivative was not made"
    curl -sf "$URL$HIT" | cmp -s - "$dir/std.jpg" || die "the derivative changed"
    [ -z "${FIRST_STD:-}" ] && FIRST_STD=$dir/std.jpg
    cmp -s "$FIRST_STD" "$dir/std.jpg" || die "$backend made another derivative than the first"
    IDMATD_PID=
}
# use_backend NAME: URL, TOKEN and IDMATD_PID of its server.
use_backend() {
    read -r URL TOKEN IDMATD_PID _ <"$WORK/$(echo "$1" | tr -c 'A-Za-z0-9\n' -)/server"
}
HIT=/v1/projects/bench/textures/Hit/images/diffuse_std.jpg

# the S3 credentials from the environment only, as idmatd wants them
IDMATD_S3_ACCESS_KEY=$(. "$WORK/s3/env" && echo "$IDMATD_S3_ACCESS_KEY")
IDMATD_S3_SECRET_KEY=$(. "$WORK/s3/env" && echo "$IDMATD_S3_SECRET_KEY")
export IDMATD_S3_ACCESS_KEY IDMATD_S3_SECRET_KEY
for b in $BACKENDS; do
    echo "starting idmatd on $b ..." >&2
    prefix=bench-$(date +%s)-$$-$(echo "$b" | tr -c "A-Za-z0-9\n" -)
    case $b in
    local) start_backend local ;;
    sqlite+s3) start_backend "$b" --blobs "$BLOBS&prefix=$prefix" ;;
    pg+s3) start_backend "$b" --database "$DATABASE" --blobs "$BLOBS&prefix=$prefix" ;;
    *) die "unknown backend $b (local, sqlite+s3, pg+s3)" ;;
    esac
done

# Every case on every backend in turn, ROUNDS times: the backends compared ran minutes apart at
# most, under the same load of the machine's other users.
r=1
while [ "$r" -le "$ROUNDS" ]; do
    for case in hit get put index up1k up4k; do
        for b in $BACKENDS; do
            use_backend "$b"
            case $case in
            hit) wrk_run "derivative hit" "$b" "$CONNS" "$URL$HIT" ;;
            get) wrk_run "GET material" "$b" "$CONNS" "$URL/v1/projects/bench/materials/Read" ;;
            put) wrk_run "PUT material" "$b" "$CONNS" -s "$WORK/put.lua" "$URL" ;;
            index) wrk_run "PUT index" "$b" "$INDEX_CONNS" -s "$WORK/index.lua" "$URL" ;;
            up1k) upload_run "upload 1K" "$b" --images-1k "$UPLOADS_1K" --images-4k 0 ;;
            up4k) upload_run "upload 4K" "$b" --images-1k 0 --images-4k "$UPLOADS_4K" ;;
            esac
        done
    done
    r=$((r + 1))
done
for b in $BACKENDS; do
    use_backend "$b"
    curl -sf -H "Authorization: Bearer $TOKEN" "$URL/metrics" >"$WORK/metrics-$b.txt" || true
    idmatd_stop
    rm "$WORK/$(echo "$b" | tr -c 'A-Za-z0-9\n' -)/server"
done

# --- report ---------------------------------------------------------------------------------
echo
echo "idmatd $("$IDMATD" version) ($IDMATD), --threads $SRV_THREADS; $(nproc) CPUs;" \
    "$(wrk -v 2>&1 | head -n 1 | cut -d' ' -f1-2) -t$WRK_THREADS -c$CONNS (PUT index -c$INDEX_CONNS) -d${DURATION}s;" \
    "upload_bench --connections $UPLOAD_CONNS"
echo "local: SQLite (synchronous=FULL) + blobs on $(df -T "$WORK" | awk 'NR == 2 { print $2 }');" \
    "sqlite+s3: SQLite + S3; pg+s3: PostgreSQL $(psql -V 2>/dev/null | awk '{ print $3 }') (Unix socket," \
    "$([ "$PG_DURABLE" = 1 ] && echo "fsync on" || echo "fsync off")) + Ceph RGW (memstore, loopback)"
echo "derivative: diffuse_std.jpg $(wc -c <"$FIRST_STD" | tr -d ' ') bytes of a 2048 PNG master;" \
    "PUT index: $INDEX_MATERIALS materials, 8 textures, 4 mappings ($(wc -c <"$WORK/index0.json" | tr -d ' ') bytes)"
echo
# the best round of each case on each backend, in the order they ran
awk -F'|' '!(($1, $2) in best) { order[++n] = $1 SUBSEP $2 }
    !(($1, $2) in best) || $4 + 0 > best[$1, $2] + 0 { best[$1, $2] = $4; line[$1, $2] = $0 }
    END { for (i = 1; i <= n; i++) print line[order[i]] }' "$RESULTS" >"$RESULTS.best"
awk -F'|' -v hz="$HZ" '
    function us(t, n) { return n > 0 ? sprintf("%.0f", t * 1e6 / hz / n) : "-" }
    BEGIN { printf "%-15s %-9s %9s %9s %9s %10s %10s %10s %8s\n", "case", "backend", "req/s",
            "p50", "p99", "idmatd us", "postgres", "ceph us", "/local" }
    { local = $2 == "local"
      printf "%-15s %-9s %9s %9s %9s %10s %10s %10s", $1, $2, $4, $5, $6, us($7, $3),
             $2 == "pg+s3" ? us($8, $3) : "-", local ? "-" : us($9, $3)
      if (local) { mine[$1] = $4; print "" }
      else if ($1 in mine) printf " %7.0f%%\n", 100 * $4 / mine[$1]
      else print "" }' "$RESULTS.best"
echo
echo "us: CPU microseconds (user + system) per request of idmatd, of the PostgreSQL server (all its"
echo "processes) and of the Ceph daemons (radosgw, ceph-osd, ceph-mon); for uploads, per image, the"
echo "engines' CPU over the whole upload_bench run (texture PUTs and the project's DELETE included)."
echo "Each the best of $ROUNDS rounds (by requests/s; all rounds in $RESULTS)."
echo "/local: requests/s over those of local. Goals: pg+s3 >= 50% on PUT material, PUT index and uploads; >= 80% on derivative hits."
