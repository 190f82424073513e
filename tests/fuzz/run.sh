#!/usr/bin/env bash
# Runs every libFuzzer target of tests/fuzz for SECONDS each (default 10), one after another:
#
#   tests/fuzz/run.sh [SECONDS]
#
# Installs clang and its fuzzer runtime when missing (scripts/install-deps.sh --fuzz),
# configures build-fuzz with clang and -DIDMAT_FUZZ=ON (ASan+UBSan), builds the targets, and
# runs each from a copy of its seed corpus (tests/fuzz/corpus/<corpus>, left unchanged), so
# what a run finds stays in build-fuzz. Prints libFuzzer's final coverage (cov: edges, ft:
# features) and execs/s per target. A crash, leak, timeout or sanitizer report fails the run:
# the input is kept as build-fuzz/crashes/<target>-crash-<sha1> (add it to the target's
# corpus as a regression seed once fixed). Exits non-zero when any target failed.
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_EACH="${1:-10}"
BUILD="${FUZZ_BUILD:-build-fuzz}"
JOBS="$(nproc 2>/dev/null || echo 2)"

./scripts/install-deps.sh --fuzz
cmake -S . -B "$BUILD" -DCMAKE_C_COMPILER=clang -DIDMAT_FUZZ=ON >/dev/null
# name and corpus of each target, as tests/fuzz/CMakeLists.txt declares them
mapfile -t targets < <(sed -n 's/^idmat_fuzz_target(\([a-z_]*\) \([a-z_]*\) .*/\1 \2/p' \
  tests/fuzz/CMakeLists.txt)
names=()
for t in "${targets[@]}"; do names+=("${t%% *}"); done
cmake --build "$BUILD" -j"$JOBS" --target "${names[@]}"

crashes="$BUILD/crashes"
logs="$BUILD/fuzz-logs"
mkdir -p "$crashes" "$logs"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

failed=0
printf '%-18s %8s %8s %10s %8s  %s\n' target cov ft execs/s corpus result
for t in "${targets[@]}"; do
  name="${t%% *}" corpus="${t##* }"
  mkdir -p "$work/$name"
  cp tests/fuzz/corpus/"$corpus"/* "$work/$name"/
  log="$logs/$name.log"
  rc=0
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1 \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$BUILD/tests/fuzz/$name" "$work/$name" -max_total_time="$SECONDS_EACH" \
    -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -artifact_prefix="$crashes/$name-" >"$log" 2>&1 || rc=$?
  # the last status line: "#123 DONE cov: 456 ft: 789 corp: 12/3456b lim: ... exec/s: 100 ..."
  line="$(grep -E '^#[0-9]+.*cov: ' "$log" | tail -n 1 || true)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$line")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$line")"
  corp="$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$line")"
  eps="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")"
  result=ok
  if [ "$rc" -ne 0 ]; then
    result="FAILED (exit $rc, see $log)"
    failed=1
  fi
  printf '%-18s %8s %8s %10s %8s  %s\n' "$name" "${cov:-?}" "${ft:-?}" "${eps:-?}" \
    "${corp:-?}" "$result"
done
if [ "$failed" -ne 0 ]; then
  echo "fuzz: failures; inputs in $crashes:" >&2
  ls "$crashes" >&2 || true
fi
exit "$failed"
