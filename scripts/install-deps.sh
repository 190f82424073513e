#!/bin/sh
# Installs the Debian packages idmatd needs and nothing else; does nothing when all are present.
# The single source of the package lists: docker/Dockerfile runs this same script.
#
#   scripts/install-deps.sh            build + test dependencies (what `make run`/`make test` need),
#                                      Chromium for the web catalog's browser test included
#   scripts/install-deps.sh --build    only what compiling idmatd needs (the image's build stage;
#                                      Node.js and npm bundle the web catalog)
#   scripts/install-deps.sh --runtime  only the shared libraries the idmatd binary links
#   scripts/install-deps.sh --fuzz     build dependencies plus clang and its libFuzzer and
#                                      sanitizer runtimes (tests/fuzz/run.sh)
#   scripts/install-deps.sh --pg       PostgreSQL 15 for scripts/test-postgres.sh
#   scripts/install-deps.sh --s3       a single-node Ceph RGW for scripts/test-s3.sh (~70 MB)
set -eu

BUILD_PKGS="build-essential cmake pkg-config
libmicrohttpd-dev libsqlite3-dev libcjson-dev libpng-dev zlib1g-dev libjpeg62-turbo-dev
libwebp-dev liblcms2-dev libarchive-dev nettle-dev libpq-dev libcurl4-openssl-dev"
TEST_PKGS="libcmocka-dev openssl unzip libpq-dev chromium"
FUZZ_PKGS="clang libclang-rt-14-dev"
PG_PKGS="postgresql libpq-dev"
S3_PKGS="radosgw ceph-mon ceph-osd curl"
RUNTIME_PKGS="libmicrohttpd12 libsqlite3-0 libcjson1 libpng16-16 zlib1g libjpeg62-turbo libwebp7
libwebpdemux2 libwebpmux3 liblcms2-2 libarchive13 libnettle8 libpq5 libcurl4"

case "${1:-}" in
  --runtime) want="$RUNTIME_PKGS" ;;
  --build) want="$BUILD_PKGS" ;;
  --fuzz) want="$BUILD_PKGS $FUZZ_PKGS" ;;
  --pg) want="$PG_PKGS" ;;
  --s3) want="$S3_PKGS" ;;
  "") want="$BUILD_PKGS $TEST_PKGS" ;;
  *) echo "usage: $0 [--build | --runtime | --fuzz | --pg | --s3]" >&2; exit 2 ;;
esac

missing=""
for p in $want; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing="$missing $p"
  fi
done
# The web catalog is bundled by esbuild (web/package.json) and the test suite's validators
# (OpenAPI lint, JSON Schema) run on Node.js; any Node >= 18 with npm will do.
case "${1:-}" in "" | --build | --fuzz) need_npm=1 ;; *) need_npm="" ;; esac
if [ -n "$need_npm" ] && ! command -v npm >/dev/null 2>&1; then
  missing="$missing nodejs npm"
fi
[ -z "$missing" ] && exit 0

echo "install-deps: installing:$missing" >&2
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
# Waits for another apt run (another build on the machine) instead of failing at once.
# shellcheck disable=SC2086
$SUDO apt-get -o DPkg::Lock::Timeout=300 install -y -q --no-install-recommends $missing
