#!/usr/bin/env bash
# The HTTP tests with every daemon they start under valgrind's memcheck: a definite or indirect
# leak, or any memory error, makes the daemon exit 99 and so fails its test (the harness judges
# a daemon's exit status; tests/http/harness.h). Builds a debug build without sanitizers in
# build-valgrind (valgrind and ASan do not mix) unless VALGRIND_BUILD names another.
#
#   tests/valgrind.sh                  # the http label without the hostile one (see below)
#   tests/valgrind.sh -R test_http_badinput   # any ctest selection instead
#
# The programs of label hostile assert peak-RSS bounds, which valgrind's own memory breaks (the
# bad-input suite skips its bound under a wrapper and is worth running: it walks every error
# path), and time-based guards (slowloris) that a 30 times slower daemon trips; select them
# with -R when wanted. Reports go to $VALGRIND_BUILD/valgrind/<pid>.log; a summary of those
# that found something is printed at the end. Exit status: ctest's, or 1 when a report has an
# error ctest did not see.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${VALGRIND_BUILD:-build-valgrind}
JOBS=${JOBS:-2}
command -v valgrind >/dev/null || { echo "valgrind.sh: valgrind is not installed (apt-get install valgrind)" >&2; exit 2; }

cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Debug -DIDMAT_SANITIZE=OFF -DIDMAT_WERROR=ON \
  -DIDMAT_HTTP_TIMEOUT=3000 >/dev/null
cmake --build "$BUILD" -j"$JOBS"

LOGS=$PWD/$BUILD/valgrind
rm -rf "$LOGS"
mkdir -p "$LOGS"
# --errors-for-leak-kinds: "possible" leaks are threads' stacks and libraries' caches still
# reachable in odd ways at exit; definite and indirect ones are ours.
export IDMAT_DAEMON_WRAPPER="valgrind --quiet --tool=memcheck --leak-check=full
  --show-leak-kinds=definite,indirect --errors-for-leak-kinds=definite,indirect
  --error-exitcode=99 --track-fds=no --num-callers=30 --log-file=$LOGS/%p.log"
IDMAT_DAEMON_WRAPPER=$(echo $IDMAT_DAEMON_WRAPPER) # one line

# libjpeg-turbo's SIMD decoders compute whole vectors from the padding of their buffers, which
# memcheck follows into the pixels of some widths (a 78 x 64 JPEG: "conditional jump depends
# on uninitialised value" in imaging/check.c, origin jinit_d_main_controller; upstream
# libjpeg-turbo issue 619). Its C paths do not: the daemons run with them.
export JSIMD_FORCENONE=1

if [ $# -eq 0 ]; then
  set -- -L http -LE hostile
fi
status=0
(cd "$BUILD" && ctest --output-on-failure -j"$JOBS" "$@") || status=$?

found=0
for f in "$LOGS"/*.log; do
  [ -s "$f" ] || continue
  found=1
  echo "---- valgrind: $f ----"
  cat "$f"
done
if [ $found -eq 1 ] && [ $status -eq 0 ]; then
  echo "valgrind.sh: valgrind reported errors the tests did not fail on (above)" >&2
  status=1
fi
[ $found -eq 0 ] && echo "valgrind.sh: no leak or memory error in any daemon ($(ls "$LOGS" | wc -l) runs)"
exit $status
