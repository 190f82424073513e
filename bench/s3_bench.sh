#!/bin/sh
# The S3 figures of bench/README.md in one run: scripts/test-s3.sh's start-up time (start to the
# first signed PUT), the memory (RSS) of the gateway's three daemons after start-up and after the
# transfers, and build/bench/s3_bench (our client next to curl --aws-sigv4). Stops the gateway.
#
#   bench/s3_bench.sh [BUILD_DIR] [s3_bench options]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
[ $# -gt 0 ] && shift
dir=$(mktemp -d "${TMPDIR:-/tmp}/s3-bench.XXXXXX")
trap '"$root/scripts/test-s3.sh" stop "$dir"; rm -rf "$dir"' EXIT

rss() {
  total=0
  for f in "$dir"/pids/*.pid; do
    kb=$(awk '/^VmRSS/ { print $2 }' "/proc/$(cat "$f")/status")
    printf '  %-8s %6d MB\n' "$(basename "$f" .pid)" $((kb / 1024))
    total=$((total + kb))
  done
  printf '  %-8s %6d MB\n' total $((total / 1024))
}

t0=$(date +%s.%N)
env=$("$root/scripts/test-s3.sh" start "$dir")
eval "$env"
t1=$(date +%s.%N)
echo "start-up (start to first signed PUT): $(awk "BEGIN { printf \"%.1f\", $t1 - $t0 }") s"
echo "RSS after start-up:"
rss
"$build/bench/s3_bench" "$@"
echo "RSS after the transfers:"
rss
