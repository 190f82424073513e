#!/bin/sh
# A stand-in for idmatd that only says how it was run, for the proof of the harness's backend
# mode (test_backend_proof.c): appends one line "COMMAND data-dir=D database=U blobs=B
# s3-key=yes|no" to $IDMAT_FAKE_LOG ("-" for a flag not given) and exits 0; as `serve` it also
# writes port 1 to --port-file and waits for SIGTERM first.
cmd=$1
shift
dir=- database=- blobs=- port_file=
while [ $# -gt 0 ]; do
  case $1 in
  --data-dir) dir=$2; shift ;;
  --data-dir=*) dir=${1#*=} ;;
  --database) database=$2; shift ;;
  --database=*) database=${1#*=} ;;
  --blobs) blobs=$2; shift ;;
  --blobs=*) blobs=${1#*=} ;;
  --port-file) port_file=$2; shift ;;
  esac
  shift
done
key=no
[ -n "${IDMATD_S3_ACCESS_KEY:-}" ] && [ -n "${IDMATD_S3_SECRET_KEY:-}" ] && key=yes
echo "$cmd data-dir=$dir database=$database blobs=$blobs s3-key=$key" >>"$IDMAT_FAKE_LOG"
if [ "$cmd" = serve ]; then
  trap 'exit 0' TERM
  [ -n "$port_file" ] && echo 1 >"$port_file"
  while :; do sleep 0.05; done
fi
exit 0
