#!/bin/sh
# derive_bench: `idmatd derive` against vipsthumbnail on a 4096 x 4096 JPEG master, in one run:
# 4096 -> 1024 JPEG, -> 512 WebP, -> 2048 JPEG; N timed repetitions of each (hyperfine when it
# is installed, else a loop), peak RSS of one more run (/usr/bin/time), output sizes, and the
# ratio of every tool's mean wall time to idmatd's (> 1: idmatd is faster). See README.md.
#
# usage: bench/derive_bench.sh [IDMATD]     (default: build/server/idmatd)
# env:   N=10 runs per command, WARMUP=2, WORK=/tmp/idmat-bench (the master is kept there)
set -eu

IDMATD=${1:-build/server/idmatd}
N=${N:-10}
WARMUP=${WARMUP:-2}
WORK=${WORK:-/tmp/idmat-bench}

die() {
    echo "derive_bench: $*" >&2
    exit 1
}
[ -x "$IDMATD" ] || die "no idmatd at $IDMATD (build first, or pass its path)"
if ! command -v vips >/dev/null || ! command -v vipsthumbnail >/dev/null; then
    die "vips and vipsthumbnail are needed: apt-get install -y libvips-tools"
fi
HAVE_HYPERFINE=0
command -v hyperfine >/dev/null && HAVE_HYPERFINE=1
HAVE_TIME=0
[ -x /usr/bin/time ] && HAVE_TIME=1
mkdir -p "$WORK"
MASTER=$WORK/master-4096.jpg

# The master: three bands of blurred Gaussian noise (different grain per band) over a woven
# sine pattern, quality 92 (libvips writes 4:4:4 at that quality): about 7 MB, entropy like a
# scanned fabric rather than a flat synthetic image, which would flatter the JPEG decoder.
if [ ! -s "$MASTER" ]; then
    echo "making $MASTER ..." >&2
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

OUT=$WORK/out
mkdir -p "$OUT"
RESULTS=$WORK/results.txt
: >"$RESULTS"

# mean_ms sd_ms min_ms cpu_ms for one command (run through sh -c, quoted as given).
measure() {
    if [ "$HAVE_HYPERFINE" = 1 ]; then
        hyperfine -N -w "$WARMUP" -r "$N" --export-csv "$WORK/hf.csv" "$1" >/dev/null 2>&1 ||
            die "failed: $1"
        # command,mean,stddev,median,user,system,min,max (seconds)
        tail -n 1 "$WORK/hf.csv" | awk -F, '{ printf "%.1f %.1f %.1f %.1f\n",
            $(NF-6)*1000, $(NF-5)*1000, $(NF-1)*1000, ($(NF-3)+$(NF-2))*1000 }'
    else
        i=0
        while [ "$i" -lt "$WARMUP" ]; do sh -c "$1" >/dev/null 2>&1; i=$((i + 1)); done
        i=0
        while [ "$i" -lt "$N" ]; do
            s=$(date +%s.%N)
            sh -c "$1" >/dev/null 2>&1 || die "failed: $1"
            e=$(date +%s.%N)
            echo "$s $e"
            i=$((i + 1))
        done | awk '{ d = ($2 - $1) * 1000; n++; sum += d; sq += d * d;
                      if (n == 1 || d < min) min = d }
                    END { m = sum / n; v = sq / n - m * m; if (v < 0) v = 0;
                          printf "%.1f %.1f %.1f n/a\n", m, sqrt(v), min }'
    fi
}

peak_kib() {
    if [ "$HAVE_TIME" = 1 ]; then
        /usr/bin/time -f %M -o "$WORK/rss" sh -c "exec $1" >/dev/null 2>&1 || die "failed: $1"
        cat "$WORK/rss"
    else
        echo n/a
    fi
}

# One row: case label, tool label, command, output file.
row() {
    set -- "$1" "$2" "$3" "$4" "$(measure "$3")"
    # shellcheck disable=SC2086 # word splitting of the four figures is wanted
    set -- "$1" "$2" "$3" "$4" $5
    rss=$(peak_kib "$3")
    bytes=$(wc -c <"$4" | tr -d ' ')
    printf '%s|%s|%s|%s|%s|%s|%s|%s\n' "$1" "$2" "$5" "$6" "$7" "$8" "$rss" "$bytes" >>"$RESULTS"
}

# vipsthumbnail writes 4:4:4 JPEG at Q >= 90 by default; idmatd's diffuse JPEG is 4:2:0, so the
# vips rows ask for 4:2:0 too (subsample-mode=on): the same output for both sides.
JOPT='[Q=90,strip,subsample-mode=on]'
WOPT='[Q=90,strip]'
for c in "1024 std jpg" "512 low webp" "2048 high jpg"; do
    # shellcheck disable=SC2086
    set -- $c
    size=$1 res=$2 ext=$3
    opt=$JOPT
    [ "$ext" = webp ] && opt=$WOPT
    label="4096->$size $ext"
    echo "timing $label ..." >&2
    row "$label" "idmatd derive" \
        "$IDMATD derive --map diffuse --res $res $MASTER $OUT/idmatd-$size.$ext" \
        "$OUT/idmatd-$size.$ext"
    row "$label" "vipsthumbnail" \
        "vipsthumbnail $MASTER -s $size -o $OUT/vips-$size.$ext$opt" "$OUT/vips-$size.$ext"
    row "$label" "vipsthumbnail --linear" \
        "vipsthumbnail $MASTER -s $size --linear -o $OUT/vipsl-$size.$ext$opt" \
        "$OUT/vipsl-$size.$ext"
    row "$label" "vipsthumbnail, 1 thread" \
        "vipsthumbnail $MASTER -s $size --vips-concurrency=1 -o $OUT/vips1-$size.$ext$opt" \
        "$OUT/vips1-$size.$ext"
done

echo
echo "idmatd: $("$IDMATD" version); $(vips --version); $(nproc) CPUs; N=$N, warm-up $WARMUP;" \
    "timer: $([ "$HAVE_HYPERFINE" = 1 ] && echo hyperfine || echo date loop)"
echo "master: $MASTER ($(wc -c <"$MASTER" | tr -d ' ') bytes, 4096x4096 RGB)"
echo
awk -F'|' '
    BEGIN { printf "%-16s %-24s %9s %7s %8s %9s %9s %9s %9s\n", "case", "tool", "mean ms",
            "sd ms", "min ms", "CPU ms", "peak KiB", "bytes", "vs idmatd" }
    { if ($2 == "idmatd derive") base = $3
      printf "%-16s %-24s %9.1f %7.1f %8.1f %9s %9s %9s %8.2fx\n", $1, $2, $3, $4, $5, $6,
             $7, $8, $3 / base }' "$RESULTS"
echo
echo "vs idmatd: the tool's mean wall time over idmatd's (above 1: idmatd is faster)."
echo "CPU ms: user + system. vipsthumbnail uses every CPU by default; idmatd derive one."
echo "Comparable: idmatd filters in linear light like --linear, but pre-shrinks JPEG in the DCT"
echo "like plain vipsthumbnail (--linear turns shrink-on-load off and decodes at full size)."
