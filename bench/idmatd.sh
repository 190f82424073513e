# shellcheck shell=sh disable=SC2034
# Sourced by the benchmark scripts (sh): an idmatd of their own on a fresh data directory.
# Needs WORK (a directory of the script's) and die() (prints and exits).
#
#   idmatd_start BINARY [ARGS...]   serve --port 0 on $WORK/data with ARGS; sets URL, TOKEN and
#                                   IDMATD_PID (the log goes to $WORK/idmatd.log)
#   idmatd_stop                     SIGTERM, and dies unless it exits 0

IDMATD_PID=

idmatd_start() {
    bin=$1
    shift
    rm -rf "$WORK/data" "$WORK/port"
    "$bin" serve --port 0 --port-file "$WORK/port" --data-dir "$WORK/data" "$@" \
        2>"$WORK/idmatd.log" &
    IDMATD_PID=$!
    n=0
    while [ ! -s "$WORK/port" ]; do
        n=$((n + 1))
        [ "$n" -lt 200 ] || die "idmatd did not start (see $WORK/idmatd.log)"
        sleep 0.05
    done
    URL=http://127.0.0.1:$(cat "$WORK/port")
    TOKEN=$(cat "$WORK/data/admin.token")
}

idmatd_stop() {
    kill "$IDMATD_PID"
    wait "$IDMATD_PID" || die "idmatd exited $? on SIGTERM"
    IDMATD_PID=
}
