#!/bin/sh
# serve_bench: idmatd serving texture files against nginx serving the same bytes from disk, in
# one run, with wrk: a derivative from the cache (diffuse_std.jpg of a 4096 master), a stored
# (uploaded) file of the same size, and the stored 4096 master itself; requests/s, transfer/s,
# latency, server CPU and the ratio idmatd/nginx. Then cold derivatives per second: TEXTURES
# textures with a 4096 master each, diffuse_std.jpg of every one asked for at once over 2..4
# client connections, against a fresh data directory each time. See README.md.
#
# usage: bench/serve_bench.sh [IDMATD]    (default: build/server/idmatd, a Release build)
# env:   DURATION=10 (s per wrk run) WRK_THREADS=2 CONNS=32 SRV_THREADS=$(nproc) (idmatd
#        --threads and nginx worker_processes) WORKERS=2 (--derive-workers) TEXTURES=20
#        COLD_CONNS="1 2 4" NGINX_PORT=18480 WORK=/tmp/idmat-serve-bench
#        MASTER=/tmp/idmat-bench/master-4096.jpg (made with vips as derive_bench.sh does)
set -eu

IDMATD=${1:-build/server/idmatd}
DURATION=${DURATION:-10}
WRK_THREADS=${WRK_THREADS:-2}
CONNS=${CONNS:-32}
SRV_THREADS=${SRV_THREADS:-$(nproc)}
WORKERS=${WORKERS:-2}
TEXTURES=${TEXTURES:-20}
COLD_CONNS=${COLD_CONNS:-1 2 4}
NGINX_PORT=${NGINX_PORT:-18480}
WORK=${WORK:-/tmp/idmat-serve-bench}
MASTER=${MASTER:-/tmp/idmat-bench/master-4096.jpg}

die() {
    echo "serve_bench: $*" >&2
    exit 1
}
[ -x "$IDMATD" ] || die "no idmatd at $IDMATD (build first, or pass its path)"
for tool in wrk nginx curl vips; do
    command -v "$tool" >/dev/null || die "$tool is needed: apt-get install -y wrk nginx curl libvips-tools"
done
mkdir -p "$WORK"
IDMATD=$(cd "$(dirname "$IDMATD")" && pwd)/$(basename "$IDMATD")

# The master: as derive_bench.sh makes it (blurred noise per band over a woven sine pattern,
# quality 92, about 7 MB): entropy like a scanned fabric.
if [ ! -s "$MASTER" ]; then
    echo "making $MASTER ..." >&2
    mkdir -p "$(dirname "$MASTER")"
    t=$WORK/gen
    mkdir -p "$t"
    for b in r g b; do vips gaussnoise "$t/$b.v" 4096 4096 --sigma 50 --mean 128; done
    vips gaussblur "$t/r.v" "$t/r2.v" 2
    vips gaussblur "$t/g.v" "$t/g2.v" 4
    vips gaussblur "$t/b.v" "$t/b2.v" 1
    vips bandjoin "$t/r2.v $t/g2.v $t/b2.v" "$t/rgb.v"
    vips sines "$t/s.v" 4096 4096 --hfreq 40 --vfreq 25
    vips linear "$t/s.v" "$t/s2.v" 40 0
    vips add "$t/rgb.v" "$t/s2.v" "$t/sum.v"
    vips cast "$t/sum.v" "$t/u.v" uchar
    vips copy "$t/u.v" "${MASTER}[Q=92,strip]"
    rm -rf "$t"
fi
# TEXTURES masters that differ in every pixel (brightness + i), so that no two share a blob, a
# cache key or a derivative. Made once, kept in $WORK/masters.
mkdir -p "$WORK/masters"
i=1
while [ "$i" -le "$TEXTURES" ]; do
    m=$WORK/masters/m$i.jpg
    [ -s "$m" ] || vips linear "$MASTER" "${m}[Q=92,strip]" 1 "$i" --uchar
    i=$((i + 1))
done

# shellcheck source=bench/idmatd.sh
. "$(dirname "$0")/idmatd.sh"
NGINX_PID=
cleanup() {
    [ -n "$IDMATD_PID" ] && kill "$IDMATD_PID" 2>/dev/null && wait "$IDMATD_PID" 2>/dev/null
    [ -n "$NGINX_PID" ] && kill -QUIT "$NGINX_PID" 2>/dev/null && wait "$NGINX_PID" 2>/dev/null
    IDMATD_PID=
    NGINX_PID=
}
trap cleanup EXIT INT TERM

# Starts idmatd on a fresh data directory; sets URL, TOKEN, IDMATD_PID.
start_idmatd() {
    idmatd_start "$IDMATD" --threads "$SRV_THREADS" --derive-workers "$WORKERS"
    api POST /v1/projects '{"Name":"bench","Visibility":"public"}' >/dev/null
}
stop_idmatd() {
    idmatd_stop
}
# api METHOD PATH JSON: a JSON request as admin; fails unless 2xx.
api() {
    curl -sf -X "$1" -H "Authorization: Bearer $TOKEN" -H 'Content-Type: application/json' \
        -d "$3" "$URL$2" || die "$1 $2 failed"
}
texture() {
    api PUT "/v1/projects/bench/textures/$1" '{"PatchSize":{"Width":0.5,"Height":0.5}}' >/dev/null
}
# upload TEXTURE FILE NAME
upload() {
    curl -sf -o /dev/null -T "$2" -H "Authorization: Bearer $TOKEN" \
        "$URL/v1/projects/bench/textures/$1/images/$3" || die "upload of $2 as $1/$3 failed"
}
metric() {
    curl -sf -H "Authorization: Bearer $TOKEN" "$URL/metrics" | awk -v m="$1" '$1 == m { print $2 }'
}
# CPU seconds (user + system) of a process and its threads; of several PIDs summed.
cpu_s() {
    for p in "$@"; do cat "/proc/$p/stat"; done |
        awk -v hz="$(getconf CLK_TCK)" '{ sub(/.*\) /, ""); t += $12 + $13 } END { printf "%.2f", t / hz }'
}

# --- cache hits and stored files ----------------------------------------------------------
echo "starting idmatd and making the files ..." >&2
start_idmatd
texture Hit
upload Hit "$MASTER" diffuse_high.jpg
WWW=$WORK/www
rm -rf "$WWW"
mkdir -p "$WWW"
curl -sf -o "$WWW/std.jpg" -D "$WORK/std.headers" "$URL/v1/projects/bench/textures/Hit/images/diffuse_std.jpg" ||
    die "the derivative was not made"
texture Stored
upload Stored "$WWW/std.jpg" diffuse_std.jpg # the derivative's bytes, now an uploaded file
cp "$MASTER" "$WWW/master.jpg"
# The same bytes from both servers, or the comparison means nothing.
for pair in "Hit/images/diffuse_std.jpg std.jpg" "Stored/images/diffuse_std.jpg std.jpg" \
    "Hit/images/diffuse_high.jpg master.jpg"; do
    # shellcheck disable=SC2086
    set -- $pair
    curl -sf "$URL/v1/projects/bench/textures/$1" | cmp -s - "$WWW/$2" || die "$1 differs from $2"
done

mkdir -p "$WORK/nginx/logs"
cat >"$WORK/nginx/nginx.conf" <<EOF
daemon off;
worker_processes $SRV_THREADS;
pid $WORK/nginx/nginx.pid;
error_log $WORK/nginx/logs/error.log warn;
events { worker_connections 4096; }
http {
    types { image/jpeg jpg; }
    default_type application/octet-stream;
    sendfile on;
    tcp_nopush on;
    keepalive_timeout 65;
    keepalive_requests 100000000;
    access_log $WORK/nginx/logs/access.log;
    client_body_temp_path $WORK/nginx/body;
    proxy_temp_path $WORK/nginx/proxy;
    fastcgi_temp_path $WORK/nginx/fastcgi;
    uwsgi_temp_path $WORK/nginx/uwsgi;
    scgi_temp_path $WORK/nginx/scgi;
    server {
        listen 127.0.0.1:$NGINX_PORT;
        root $WWW;
    }
}
EOF
nginx -p "$WORK/nginx" -e "$WORK/nginx/logs/error.log" -c "$WORK/nginx/nginx.conf" &
NGINX_PID=$!
NGINX=http://127.0.0.1:$NGINX_PORT
n=0
until curl -sf -o /dev/null "$NGINX/std.jpg"; do
    n=$((n + 1))
    [ "$n" -lt 100 ] || die "nginx did not start on port $NGINX_PORT (see $WORK/nginx/logs)"
    sleep 0.05
done
curl -sf "$NGINX/std.jpg" | cmp -s - "$WWW/std.jpg" || die "nginx serves other bytes"
NGINX_PIDS="$NGINX_PID $(pgrep -P "$NGINX_PID" | tr '\n' ' ')"

RESULTS=$WORK/results.txt
: >"$RESULTS"
# run CASE SERVER URL PIDS...: one wrk run; a line of figures into $RESULTS.
run() {
    label=$1 server=$2 url=$3
    shift 3
    c0=$(cpu_s "$@")
    wrk -t"$WRK_THREADS" -c"$CONNS" -d"${DURATION}s" --latency "$url" >"$WORK/wrk.out" 2>&1 ||
        die "wrk failed: $(cat "$WORK/wrk.out")"
    c1=$(cpu_s "$@")
    awk -v label="$label" -v server="$server" -v cpu="$(echo "$c0 $c1" | awk '{ printf "%.2f", $2 - $1 }')" '
        $1 == "Latency" && NF == 5 { avg = $2 }
        $1 == "50%" { p50 = $2 }
        $1 == "99%" { p99 = $2 }
        $1 == "Requests/sec:" { rps = $2 }
        $1 == "Transfer/sec:" { tps = $2 }
        /Non-2xx/ { bad = $NF }
        /Socket errors/ { errs = $0 }
        END { if (bad != "" || errs != "") { print "BAD " server " " label ": " bad " non-2xx " errs > "/dev/stderr"; exit 1 }
              printf "%s|%s|%s|%s|%s|%s|%s|%s\n", label, server, rps, tps, avg, p50, p99, cpu }' \
        "$WORK/wrk.out" >>"$RESULTS" || die "errors in the $server run of $label (see $WORK/wrk.out)"
}
P=/v1/projects/bench/textures
for c in "derivative hit (std.jpg)|$P/Hit/images/diffuse_std.jpg|std.jpg" \
    "stored file (std.jpg)|$P/Stored/images/diffuse_std.jpg|std.jpg" \
    "stored 4096 master|$P/Hit/images/diffuse_high.jpg|master.jpg"; do
    label=${c%%|*}
    rest=${c#*|}
    path=${rest%%|*}
    file=${rest#*|}
    echo "wrk: $label ..." >&2
    run "$label" idmatd "$URL$path" "$IDMATD_PID"
    # shellcheck disable=SC2086
    run "$label" nginx "$NGINX/$file" $NGINX_PIDS
done
HITS=$(metric idmatd_derive_cache_hits_total)
COMPUTED=$(metric idmatd_derive_computed_total)
kill -QUIT "$NGINX_PID"
wait "$NGINX_PID" || true
NGINX_PID=
stop_idmatd

# --- cold derivatives -----------------------------------------------------------------------
COLD=$WORK/cold.txt
: >"$COLD"
for conns in $COLD_CONNS; do
    echo "cold: $TEXTURES derivatives over $conns connections ..." >&2
    start_idmatd
    cfg=$WORK/cold.curl
    : >"$cfg"
    i=1
    while [ "$i" -le "$TEXTURES" ]; do
        texture "C$i"
        upload "C$i" "$WORK/masters/m$i.jpg" diffuse_high.jpg
        printf 'url = "%s%s/C%s/images/diffuse_std.jpg"\noutput = "/dev/null"\n' "$URL" "$P" "$i" >>"$cfg"
        i=$((i + 1))
    done
    c0=$(cpu_s "$IDMATD_PID")
    s=$(date +%s.%N)
    # curl 7.88 draws its parallel progress meter despite -s: stderr goes to a file
    curl -Z --parallel-max "$conns" --parallel-immediate -s -S -K "$cfg" -w '%{http_code}\n' \
        >"$WORK/cold.codes" 2>"$WORK/cold.err" || die "cold: curl failed: $(tail -c 300 "$WORK/cold.err")"
    e=$(date +%s.%N)
    c1=$(cpu_s "$IDMATD_PID")
    ok=$(grep -c '^200$' "$WORK/cold.codes" || true)
    [ "$ok" -eq "$TEXTURES" ] || die "cold: only $ok of $TEXTURES answers were 200: $(sort "$WORK/cold.codes" | uniq -c | tr '\n' ' ')"
    made=$(metric idmatd_derive_computed_total)
    [ "$made" -eq "$TEXTURES" ] || die "cold: $made derivatives computed, want $TEXTURES"
    echo "$conns $s $e $c0 $c1" | awk -v n="$TEXTURES" '{ t = $3 - $2
        printf "%s|%.2f|%.1f|%.0f|%.2f\n", $1, t, n / t, t * 1000 / n, $5 - $4 }' >>"$COLD"
    stop_idmatd
done

# --- report ---------------------------------------------------------------------------------
echo
echo "idmatd: $("$IDMATD" version) ($IDMATD), --threads $SRV_THREADS, --derive-workers $WORKERS;" \
    "$(nginx -v 2>&1 | sed 's/.*: //'), worker_processes $SRV_THREADS, sendfile on;" \
    "$(wrk -v 2>&1 | head -n 1 | cut -d' ' -f1-2); $(nproc) CPUs"
echo "files: std.jpg $(wc -c <"$WWW/std.jpg" | tr -d ' ') bytes" \
    "($(grep -i '^x-image-width' "$WORK/std.headers" | tr -d '\r' | cut -d' ' -f2)x$(grep -i '^x-image-height' "$WORK/std.headers" | tr -d '\r' | cut -d' ' -f2))," \
    "master $(wc -c <"$WWW/master.jpg" | tr -d ' ') bytes (4096x4096); both servers log every request to a file"
echo "wrk -t$WRK_THREADS -c$CONNS -d${DURATION}s --latency URL; idmatd: $HITS cache hits, $COMPUTED derivative computed"
echo
awk -F'|' '
    BEGIN { printf "%-26s %-7s %10s %11s %9s %9s %9s %8s %8s\n", "case", "server", "req/s",
            "transfer/s", "lat avg", "lat p50", "lat p99", "CPU s", "idmatd/" }
    { printf "%-26s %-7s %10s %11s %9s %9s %9s %8s", $1, $2, $3, $4, $5, $6, $7, $8
      if ($2 == "idmatd") { mine = $3; print "" }
      else printf " %7.0f%%\n", 100 * mine / $3 }' "$RESULTS"
echo
echo "idmatd/nginx: requests/s of idmatd over nginx's on the same bytes (goal: at least 80%)."
echo "CPU s: user + system seconds of the server's processes during the run (wrk runs on the same CPUs)."
echo
echo "cold derivatives: $TEXTURES textures, a different 4096x4096 master each (diffuse_high.jpg)," \
    "GET diffuse_std.jpg of every one, curl --parallel, fresh data directory, --derive-workers $WORKERS"
awk -F'|' '
    BEGIN { printf "%-12s %8s %14s %16s %12s\n", "connections", "wall s", "derivatives/s",
            "ms/derivative", "server CPU s" }
    { printf "%-12s %8s %14s %16s %12s\n", $1, $2, $3, $4, $5 }' "$COLD"
