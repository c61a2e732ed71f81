#!/usr/bin/env bash
# What `make test` needs from the machine, done where it can be done:
# Debian's chromium for the browser tests and bubblewrap for the sandboxed
# student code (installed when run as root) and
# the local PostgreSQL (started if installed and down). Prints the
# environment pytest should get: DYNOLAB_TEST_NO_POSTGRES=1 when PostgreSQL
# cannot be reached, so those tests skip with that reason instead of failing.
set -uo pipefail

chromium="${DYNOLAB_CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$chromium" ] && ! command -v "$chromium" >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
        echo "make test: installing Debian's chromium for the browser tests…" >&2
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq && apt-get install -y -qq chromium >/dev/null
    else
        echo "make test: no Chromium at $chromium: install Debian's chromium package (as root) or set DYNOLAB_CHROMIUM" >&2
    fi
fi
if ! command -v bwrap >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
        echo "make test: installing Debian's bubblewrap for the sandboxed student code…" >&2
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq && apt-get install -y -qq bubblewrap >/dev/null
    else
        echo "make test: no bwrap: install Debian's bubblewrap package (as root) for the sandbox tests" >&2
    fi
fi

pg_host=127.0.0.1 pg_port=5432
pg_up() { command -v pg_isready >/dev/null 2>&1 && pg_isready -h "$pg_host" -p "$pg_port" -q 2>/dev/null; }
if ! pg_up && [ "$(id -u)" = "0" ] && command -v pg_ctlcluster >/dev/null 2>&1 && [ -d /etc/postgresql ]; then
    echo "make test: starting the local PostgreSQL…" >&2
    pg_ctlcluster --skip-systemctl-redirect "$(ls /etc/postgresql | head -n 1)" main start >/dev/null 2>&1 || true
    for _ in 1 2 3 4 5 6 7 8 9 10; do pg_up && break; sleep 0.5; done
fi
if [ -z "${DYNOLAB_TEST_PG:-}" ] && ! pg_up; then
    echo "make test: no PostgreSQL at postgres@$pg_host:$pg_port/test: its tests will be skipped (pytest's summary lists them)" >&2
    echo "DYNOLAB_TEST_NO_POSTGRES=1"
fi
