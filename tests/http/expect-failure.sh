#!/bin/sh
# expect-failure.sh MUST_MATCH MUST_NOT_MATCH PROGRAM [ARGS...]: runs PROGRAM, shows its output,
# and succeeds only when it exits non-zero, its output matches the extended regular expression
# MUST_MATCH, and (unless MUST_NOT_MATCH is "-") does not match MUST_NOT_MATCH. For the harness
# tests: a test program that must fail, and for the reason named.
must="$1" mustnot="$2"
shift 2
out=$("$@" 2>&1)
rc=$?
printf '%s\n' "$out"
if [ "$rc" -eq 0 ]; then
    echo "expect-failure: $1 exited 0; it should have failed" >&2
    exit 1
fi
if ! printf '%s\n' "$out" | grep -Eq -- "$must"; then
    echo "expect-failure: $1 exited $rc, but its output lacks /$must/" >&2
    exit 1
fi
if [ "$mustnot" != - ] && printf '%s\n' "$out" | grep -Eq -- "$mustnot"; then
    echo "expect-failure: $1 exited $rc, but its output has /$mustnot/" >&2
    exit 1
fi
echo "expect-failure: $1 failed (exit $rc) as it should"
