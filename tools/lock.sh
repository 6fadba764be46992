#!/usr/bin/env bash
# Refresh requirements/lock.txt: resolve tbexp's declared ranges afresh in a throw-away venv and
# freeze the result (every package, exact versions). `make lock` runs this; commit the lock it
# writes together with the change that needed it, after `make test` passed on it.
#
# The lock is a pip constraints file (`pip install -c requirements/lock.txt ...`), the format
# pip, pip-tools and uv all read. It covers the runtime and every extra that a tier of the
# test suite uses (test, cluster, ui), for CPython 3.11 on Linux x86-64.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}
EXTRAS=${EXTRAS:-test,cluster,ui}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "lock: resolving tbexp[$EXTRAS] in a fresh venv (about 2 minutes)..."
"$PY" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install --quiet --upgrade pip uv  # uv: what tools/setup.sh installs with
"$tmp/venv/bin/python" -m pip install --quiet ".[$EXTRAS]"
{
  echo "# The resolved environment that CI tested: tools/lock.sh (make lock) writes it; do not edit."
  echo "# $("$tmp/venv/bin/python" -c 'import platform,sys; print(f"CPython {platform.python_version()} on {sys.platform}-{platform.machine()}")'), extras: $EXTRAS"
  echo "pip==$("$tmp/venv/bin/python" -m pip --version | awk '{print $2}')"
  "$tmp/venv/bin/python" -m pip freeze --all --exclude-editable | grep -viE '^(tbexp|pip)( @|==)' | LC_ALL=C sort -f
} > requirements/lock.txt
echo "lock: wrote requirements/lock.txt ($(grep -vc '^#' requirements/lock.txt) packages)"
