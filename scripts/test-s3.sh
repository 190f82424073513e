#!/bin/sh
# A throwaway S3 server for tests: a single-node Ceph cluster (one mon, one OSD on memstore, no
# mgr, pools of size 1, no cephx) with a RADOS Gateway (beast) on 127.0.0.1, all in DIR, all
# data in memory. A real S3 implementation: it checks SigV4 signatures and payload hashes.
#
#   scripts/test-s3.sh start DIR   starts it, creates the test user and bucket, waits until a
#                                  signed PUT works, prints the environment (as `env`)
#   scripts/test-s3.sh env DIR     prints `export IDMATD_S3_...=...` for a running gateway
#   scripts/test-s3.sh stop DIR    kills every daemon it started in DIR, also after a failed
#                                  start; does nothing when none runs
#
# Installs `radosgw ceph-mon ceph-osd` when missing. The keys are fixed test keys, printed on
# purpose: this server holds nothing but test data and listens on loopback only. A failed start
# prints the daemons' logs and stops what it started. Ports: free ones picked at start
# (IDMAT_S3_PORT sets the gateway's). See ../shared/design.md, Scale-out, for the settings.
set -eu

usage() {
  echo "usage: $0 start|stop|env DIR" >&2
  exit 2
}
[ $# -eq 2 ] || usage
cmd=$1
mkdir -p "$2"
DIR=$(cd "$2" && pwd)
CONF=$DIR/ceph.conf
PIDS=$DIR/pids
LOGS=$DIR/log

ACCESS_KEY=IDMATTESTACCESSKEY01
SECRET_KEY=idmat-test-secret-key-not-a-secret-0001
REGION=us-east-1
BUCKET=idmat-test


free_port() {
  python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'
}

endpoint() {
  echo "http://127.0.0.1:$(cat "$DIR/rgw.port")"
}

# The environment of the running gateway, also kept in DIR/env for programs (the tests).
print_env() {
  ep=$(endpoint)
  {
    echo "export IDMATD_S3_ENDPOINT='$ep'"
    echo "export IDMATD_S3_REGION='$REGION'"
    echo "export IDMATD_S3_BUCKET='$BUCKET'"
    echo "export IDMATD_S3_ACCESS_KEY='$ACCESS_KEY'"
    echo "export IDMATD_S3_SECRET_KEY='$SECRET_KEY'"
    echo "export IDMATD_BLOBS='s3://$BUCKET?endpoint=$ep&region=$REGION'"
  } >"$DIR/env"
  cat "$DIR/env"
}

# The daemons run in the foreground of a detached session (setsid), logs to files, so that
# their pid is known at once (stop works whatever happened) and nobody's pipe is held open.
spawn() {
  name=$1
  shift
  setsid "$@" </dev/null >>"$LOGS/$name.out" 2>&1 &
  echo $! >"$PIDS/$name.pid"
}

start_osd() {
  spawn osd.0 ceph-osd -c "$CONF" -i 0 -f
}

start_rgw() {
  spawn rgw radosgw -c "$CONF" -n client.rgw -f
}

# A pid of ours: alive and started with our ceph.conf (a recycled pid is someone else's).
ours() {
  [ -r "/proc/$1/cmdline" ] && tr '\0' ' ' <"/proc/$1/cmdline" | grep -qF "$CONF"
}

stop_all() {
  [ -d "$PIDS" ] || return 0
  for f in "$PIDS"/*.pid; do
    [ -f "$f" ] || continue
    pid=$(cat "$f")
    if ours "$pid"; then kill -TERM "$pid" 2>/dev/null || true; fi
  done
  # Everything is in memory, nothing to flush: a second for a clean exit, then KILL.
  i=0
  for f in "$PIDS"/*.pid; do
    [ -f "$f" ] || continue
    pid=$(cat "$f")
    while ours "$pid" && [ $i -lt 10 ]; do
      sleep 0.1
      i=$((i + 1))
    done
    if ours "$pid"; then kill -KILL "$pid" 2>/dev/null || true; fi
    j=0
    while ours "$pid" && [ $j -lt 50 ]; do # gone before stop returns
      sleep 0.1
      j=$((j + 1))
    done
    rm -f "$f"
  done
}

fail() {
  echo "test-s3: $*" >&2
  for f in "$LOGS"/*; do
    [ -f "$f" ] || continue
    echo "---- $f (last 40 lines)" >&2
    tail -n 40 "$f" >&2
  done
  stop_all
  exit 1
}

# A signed request with curl; prints the HTTP status.
signed() {
  method=$1
  path=$2
  shift 2
  curl -s -o "$DIR/last-response" -w '%{http_code}' --max-time 5 -X "$method" \
    --aws-sigv4 "aws:amz:$REGION:s3" --user "$ACCESS_KEY:$SECRET_KEY" \
    -H "x-amz-content-sha256: UNSIGNED-PAYLOAD" "$@" "$(endpoint)$path" || echo 000
}

# Runs a ceph CLI command against our mon, with a timeout (the CLI waits forever otherwise).
ceph_cli() {
  timeout 30 ceph -c "$CONF" --connect-timeout 20 "$@"
}

write_conf() {
  fsid=$(cat /proc/sys/kernel/random/uuid)
  mon_port=$(free_port)
  rgw_port=${IDMAT_S3_PORT:-$(free_port)}
  echo "$rgw_port" >"$DIR/rgw.port"
  cat >"$CONF" <<EOF
[global]
fsid = $fsid
mon host = v1:127.0.0.1:$mon_port
mon initial members = a
ms bind msgr2 = false
ms mon client mode = crc
auth cluster required = none
auth service required = none
auth client required = none
auth allow insecure global id reclaim = true
keyring = $DIR/keyring
run dir = $DIR/run
admin socket = $DIR/run/\$name.asok
log file = $LOGS/\$name.log
pid file = $DIR/run/\$name.pid
log to stderr = false
err to stderr = true
crash dir = $DIR/crash
osd pool default size = 1
osd pool default min size = 1
osd pool default pg num = 8
osd pool default pgp num = 8
osd pool default pg autoscale mode = off
osd crush chooseleaf type = 0
mon allow pool size one = true
mon allow pool delete = true
mon max pg per osd = 1000
mon data avail warn = 2
mon data avail crit = 1
mon warn on pool no redundancy = false
paxos propose interval = 0.05
[mon]
mon data = $DIR/mon/\$name
mon cluster log file = $LOGS/cluster.log
[osd]
osd data = $DIR/osd/\$name
osd objectstore = memstore
memstore device bytes = 2147483648
osd max object size = 1073741824
[client]
rgw data = $DIR/rgw
rgw frontends = beast endpoint=127.0.0.1:$rgw_port
rgw enable usage log = false
rgw dns name = 127.0.0.1
EOF
}

case "$cmd" in
start)
  "$(dirname "$0")/install-deps.sh" --s3 >&2
  if [ -f "$DIR/rgw.port" ] && [ "$(signed HEAD "/$BUCKET")" = 200 ]; then
    print_env
    exit 0
  fi
  stop_all
  rm -rf "$DIR/mon" "$DIR/osd" "$DIR/rgw" "$DIR/run" "$LOGS" "$PIDS" "$DIR/crash" "$DIR/monmap" \
    "$DIR/keyring"
  mkdir -p "$DIR/mon/mon.a" "$DIR/osd/osd.0" "$DIR/rgw" "$DIR/run" "$LOGS" "$PIDS" "$DIR/crash"
  write_conf
  t0=$(date +%s.%N)

  # mon: an empty keyring is enough without cephx; a monmap with the one mon.
  ceph-authtool --create-keyring "$DIR/keyring" --gen-key -n mon. --cap mon 'allow *' \
    >"$LOGS/setup.log" 2>&1 || fail "ceph-authtool failed"
  monmaptool --create --fsid "$(sed -n 's/^fsid = //p' "$CONF")" \
    --addv a "[$(sed -n 's/^mon host = //p' "$CONF")]" "$DIR/monmap" >>"$LOGS/setup.log" 2>&1 ||
    fail "monmaptool failed"
  ceph-mon -c "$CONF" -i a --mkfs --monmap "$DIR/monmap" --keyring "$DIR/keyring" \
    >>"$LOGS/setup.log" 2>&1 || fail "ceph-mon --mkfs failed"
  spawn mon.a ceph-mon -c "$CONF" -i a -f

  # osd: registered with the mon, then its (memory) store made and started.
  uuid=$(cat /proc/sys/kernel/random/uuid)
  # The mon may not serve commands yet (EPERM, a zero fsid): retried; `osd new` with the same
  # uuid gives the same id.
  i=0
  until id=$(ceph_cli osd new "$uuid" 2>>"$LOGS/setup.log"); do
    i=$((i + 1))
    [ $i -lt 50 ] || fail "ceph osd new kept failing"
    ours "$(cat "$PIDS/mon.a.pid")" || fail "mon.a exited during start-up"
    sleep 0.2
  done
  [ "$id" = 0 ] || fail "unexpected OSD id '$id'"
  ceph-osd -c "$CONF" -i 0 --mkfs --osd-uuid "$uuid" >>"$LOGS/setup.log" 2>&1 ||
    fail "ceph-osd --mkfs failed"
  start_osd

  # The gateway creates its pools itself; the user needs them, so it comes after.
  start_rgw
  # A daemon's first commands to a mon that has just come up are sometimes refused ('wrong
  # fsid': the client has no monmap yet) and the OSD then exits (1 start in 4 here): such a
  # daemon is started again, a few times at most.
  i=0
  restarts=0
  until [ "$(curl -s -o /dev/null -w '%{http_code}' --max-time 2 "$(endpoint)/" || true)" = 200 ]; do
    i=$((i + 1))
    [ $i -lt 300 ] || fail "radosgw did not answer on $(endpoint) within 60 s"
    ours "$(cat "$PIDS/mon.a.pid")" || fail "mon.a exited during start-up"
    for d in osd rgw; do
      pidf=$PIDS/$d.pid
      [ $d = osd ] && pidf=$PIDS/osd.0.pid
      ours "$(cat "$pidf")" && continue
      restarts=$((restarts + 1))
      [ $restarts -le 5 ] || fail "$d kept exiting during start-up"
      echo "test-s3: $d exited during start-up; starting it again" >>"$LOGS/setup.log"
      "start_$d"
    done
    sleep 0.2
  done
  timeout 60 radosgw-admin -c "$CONF" -n client.rgw user create --uid=idmat-test \
    --display-name="idmatd tests" --access-key="$ACCESS_KEY" --secret-key="$SECRET_KEY" \
    >>"$LOGS/setup.log" 2>&1 || fail "radosgw-admin user create failed"
  i=0
  while :; do
    st=$(signed PUT "/$BUCKET")
    [ "$st" = 200 ] && break
    i=$((i + 1))
    [ $i -lt 100 ] || fail "creating the bucket kept failing (HTTP $st): $(cat "$DIR/last-response")"
    sleep 0.2
  done
  st=$(signed PUT "/$BUCKET/.ready" --data-binary ready)
  [ "$st" = 200 ] || fail "a signed PUT failed (HTTP $st): $(cat "$DIR/last-response")"
  st=$(signed DELETE "/$BUCKET/.ready")
  [ "$st" = 204 ] || fail "a signed DELETE failed (HTTP $st)"
  t1=$(date +%s.%N)
  echo "test-s3: up in $(awk "BEGIN { printf \"%.1f\", $t1 - $t0 }") s" >&2
  print_env
  ;;
env)
  [ -f "$DIR/rgw.port" ] || { echo "test-s3: nothing started in $DIR" >&2; exit 1; }
  print_env
  ;;
stop)
  stop_all
  rm -f "$DIR/env"
  ;;
*) usage ;;
esac
