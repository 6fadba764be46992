#!/usr/bin/env bash
# Create (or refresh) a venv with exactly the locked environment, then tbexp itself (editable).
#   tools/setup.sh VENV LOCK EXTRAS [PY]
# `make setup` runs it with .venv, requirements/lock.txt and test,cluster,ui. It prints one line
# per step and a running count while pip works, and pip's own output only when pip fails.
set -euo pipefail
venv=$1 lock=$2 extras=$3 py=${4:-python3}
log=$(mktemp)
trap 'rm -f "$log"' EXIT
pins=$(grep -c '^[A-Za-z0-9]' "$lock")
# pip handles about as many packages as the full lock pins, also for a file that pins only some
# of them (requirements/lowest.txt: the core dependencies at their floors, the rest resolved)
full=requirements/lock.txt n=$pins
if [ "$lock" != "$full" ] && [ -f "$full" ]; then n=$(grep -c '^[A-Za-z0-9]' "$full"); fi
tty=0; [ -t 1 ] && tty=1  # a counter on a terminal, a line every 25 packages in a log
pip_step() {  # pip_step WHAT ARGS...: run pip, showing a count of the packages it has handled
  local what=$1; shift
  if ! "$venv/bin/python" -m pip --disable-pip-version-check --no-input "$@" 2>&1 | tee "$log" \
      | awk -v what="$what" -v n="$n" -v tty="$tty" '
          /^(Collecting|Requirement already satisfied|Obtaining)/ {
            k++
            if (tty) { printf "\rsetup: %s: %d of ~%d packages", what, k, n; fflush() }
            else if (k % 25 == 0) { printf "setup: %s: %d of ~%d packages\n", what, k, n; fflush() }
          }
          END { if (k && tty) printf "\n" }'; then
    echo "setup: pip failed while $what; its output:" >&2
    cat "$log" >&2
    exit 1
  fi
}
echo "setup: creating $venv with $($py --version 2>&1)"
"$py" -m venv "$venv"
pip_step "pinning pip" install -c "$lock" pip
if [ "$pins" = "$n" ]; then
  echo "setup: installing the locked environment ($lock, $n packages; 1-3 minutes on a fresh machine)"
else
  echo "setup: installing $pins pinned packages ($lock) and the rest resolved (~$n packages; 1-3 minutes on a fresh machine)"
fi
pip_step "installing" install -c "$lock" -e ".[$extras]"
echo "setup: done. Put tbexp on your PATH with:  . $venv/bin/activate   (or call $venv/bin/tbexp)"
