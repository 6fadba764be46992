#!/usr/bin/env bash
# Create (or refresh) a venv with exactly the locked environment, then tbexp itself (editable),
# then compile tbexp's numba kernels into their cache (`tbexp compile`).
#   tools/setup.sh VENV LOCK EXTRAS [PY]
# `make setup` runs it with .venv, requirements/lock.txt and test,cluster,ui. It prints one line
# per step, and the installer's own output only when it fails.
# The packages are installed by uv (the version the lock pins, installed first by pip), which
# reads the same constraints file as pip and installs the 135 packages in about 30 s where pip
# takes 1-3 min; if uv cannot be had, pip installs them (TBEXP_INSTALLER=pip asks for pip).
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
if [ "$pins" = "$n" ]; then
  what="the locked environment ($lock, $n packages)"
else
  what="$pins pinned packages ($lock) and the rest resolved (~$n packages)"
fi
uv=
if [ "${TBEXP_INSTALLER:-uv}" = uv ] && grep -q '^uv==' "$full"; then
  # uv's version is the full lock's, whichever file the packages come from
  if "$venv/bin/python" -m pip --disable-pip-version-check --no-input install --quiet \
       -c "$full" pip uv >"$log" 2>&1; then
    uv=$venv/bin/uv
  else
    echo "setup: uv could not be installed (pip's last lines below); installing with pip instead"
    tail -n 3 "$log"
  fi
fi
if [ -n "$uv" ]; then
  echo "setup: installing $what with uv $("$uv" --version | awk '{print $2}')"
  # --compile-bytecode: as pip does; where PYTHONDONTWRITEBYTECODE is set (CI), nothing else ever
  # writes the .pyc files, and every process would compile mlflow's modules again (5 s instead of 2)
  if ! "$uv" pip install --compile-bytecode --python "$venv/bin/python" -c "$lock" -e ".[$extras]" >"$log" 2>&1; then
    echo "setup: uv failed while installing; its output:" >&2
    cat "$log" >&2
    exit 1
  fi
  grep -E '^(Resolved|Installed|Bytecode compiled) ' "$log" | sed 's/^/setup: /'
else
  pip_step "pinning pip" install -c "$lock" pip
  echo "setup: installing $what with pip (1-3 minutes on a fresh machine)"
  pip_step "installing" install -c "$lock" -e ".[$extras]"
fi
echo "setup: compiling tbexp's numba kernels into their cache (tbexp compile; a minute, once)"
if ! "$venv/bin/tbexp" compile >"$log" 2>&1; then
  # not fatal: each kernel then compiles on its first use
  echo "setup: tbexp compile failed (the kernels compile on first use instead); its last lines:"
  tail -n 5 "$log"
else
  sed 's/^tbexp compile: /setup: /' "$log"
fi
echo "setup: done. Put tbexp on your PATH with:  . $venv/bin/activate   (or call $venv/bin/tbexp)"
