#!/bin/sh
# A daemon on PostgreSQL outlives its database server: while the server is down every request
# that needs it is answered 503 with Retry-After (problem+json) and /healthz says 503; once
# the server is back the very next requests succeed, with no restart of idmatd and nothing
# acknowledged lost. The cluster is the test's own (a restart would cut off the other tests'
# daemons on the shared one).
#
#   test_pg_restart.sh IDMATD SCRIPTS_DIR WORK_DIR
set -eu
IDMATD=$1
SCRIPTS=$2
WORK=$3
rm -rf "$WORK"
mkdir -p "$WORK/data"
PG="$SCRIPTS/test-postgres.sh"
pid=""
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
  "$PG" stop "$WORK/pg" >/dev/null 2>&1 || true
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  echo "---- idmatd log ----" >&2
  tail -20 "$WORK/log" >&2 || true
  exit 1
}

"$PG" start "$WORK/pg" >/dev/null
. "$WORK/pg/env"
"$IDMATD" serve --port 0 --port-file "$WORK/port" --data-dir "$WORK/data" \
  --database "$IDMATD_DATABASE" >"$WORK/log" 2>&1 &
pid=$!
i=0
while [ ! -s "$WORK/port" ]; do
  i=$((i + 1))
  [ $i -lt 200 ] || fail "idmatd did not start"
  sleep 0.05
done
BASE="http://127.0.0.1:$(cat "$WORK/port")"
AUTH="Authorization: Bearer $(cat "$WORK/data/admin.token")"
JSON="Content-Type: application/json"

# status METHOD PATH [BODY]: the HTTP status; the body in $WORK/body, the headers in $WORK/head
status() {
  if [ $# -gt 2 ]; then
    curl -s -o "$WORK/body" -D "$WORK/head" -w '%{http_code}' -X "$1" -H "$AUTH" -H "$JSON" \
      --data-binary "$3" "$BASE$2"
  else
    curl -s -o "$WORK/body" -D "$WORK/head" -w '%{http_code}' -X "$1" -H "$AUTH" "$BASE$2"
  fi
}
expect() { # WANT METHOD PATH [BODY]
  want=$1
  shift
  got=$(status "$@")
  [ "$got" = "$want" ] || fail "$1 $2: $got, want $want: $(head -c 300 "$WORK/body")"
}

expect 201 POST /v1/projects '{"Name":"Oak","Title":"t","Visibility":"public"}'
expect 201 PUT /v1/projects/Oak/materials/Before '{"Shininess":1}'

# A restart: the connections of idmatd's pool are all broken; the next requests get new ones.
"$PG" pause "$WORK/pg"
"$PG" resume "$WORK/pg"
expect 200 GET /v1/projects/Oak/materials/Before
expect 201 PUT /v1/projects/Oak/materials/AfterRestart '{"Shininess":2}'

# Down: 503 with Retry-After, a problem document; reads of what needs no database still work.
"$PG" pause "$WORK/pg"
expect 503 GET /v1/projects/Oak/materials/Before
grep -qi '^Content-Type: application/problem+json' "$WORK/head" || fail "503 without problem+json"
grep -qi '^Retry-After:' "$WORK/head" || fail "503 without Retry-After"
expect 503 PUT /v1/projects/Oak/materials/WhileDown '{"Shininess":3}'
grep -qi '^Retry-After:' "$WORK/head" || fail "write 503 without Retry-After"
expect 503 GET /healthz

# Back: everything acknowledged is there, the refused write is not, writes work again.
"$PG" resume "$WORK/pg"
expect 200 GET /healthz
expect 200 GET /v1/projects/Oak/materials/Before
expect 200 GET /v1/projects/Oak/materials/AfterRestart
expect 404 GET /v1/projects/Oak/materials/WhileDown
expect 201 PUT /v1/projects/Oak/materials/WhileDown '{"Shininess":3}'
kill -0 "$pid" || fail "idmatd died"
echo "ok: idmatd outlived two stops of its PostgreSQL server"
