# Quick start:  make run   (set up, then the paper's study in simulation -> runs/mlflow.db)
#               make test  (set up, then the default test tier: what the README and CI run first)
# Tiers (all run by .ci/run): test, test-integration (real servers, the browser, wheels in fresh
# venvs), test-slow (1080p clips, the full paper), test-lowest (the lowest declared versions).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements/lock.txt
EXTRAS := test,cluster,ui
STAMP := $(VENV)/.installed
PYTEST := $(BIN)/python -m pytest
# both cores (pytest-xdist); tests that share a service get it once per worker; worksteal: an idle
# worker takes tests queued for the other, so neither waits at the end while the other has a queue
XDIST ?= -n 2 --dist worksteal

.PHONY: setup run paper test test-integration test-slow test-lowest test-cluster test-all lock bench clean

$(STAMP): pyproject.toml $(LOCK)
	@tools/setup.sh $(VENV) $(LOCK) $(EXTRAS) $(PY)
	@touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/tbexp -m case=case1,case2,case3

paper: $(STAMP)
	$(BIN)/tbexp paper

test: $(STAMP)
	$(PYTEST) -q $(XDIST) -m "not slow and not integration and not cluster"

# two workers, as the other tiers: three (these tests spend much of their time waiting) were not
# faster (771 and 723 s against 680-896 s), and under their load a kill -9 test once found a
# sweep's tests logged twice after its rerun (docs/testing.md)
INTEGRATION_XDIST ?= -n 2 --dist worksteal
test-integration: $(STAMP)
	$(PYTEST) -q $(INTEGRATION_XDIST) --durations=15 -m "integration and not cluster"

test-slow: $(STAMP)
	$(PYTEST) -q $(XDIST) --durations=10 -m "slow and not integration and not cluster"

# The lowest versions of the core dependencies that pyproject allows (requirements/lowest.txt),
# in their own venv with the test and cluster extras (the default tier runs hydra-submitit-launcher's
# submitit_local), on the default tier.
# Its numba (an older one) keeps its compiled kernels apart, in .venv-lowest: numba drops a cache
# that another numba version wrote, so the two venvs would otherwise recompile each other's.
test-lowest: export NUMBA_CACHE_DIR = $(CURDIR)/.venv-lowest/numba-cache
test-lowest:
	@tools/setup.sh .venv-lowest requirements/lowest.txt test,cluster $(PY)
	.venv-lowest/bin/python -m pytest -q $(XDIST) -m "not slow and not integration and not cluster" -p no:cacheprovider \
	  --ignore=tests/test_lint.py  # types and lint are checked against the lock's stubs and tools (make test)

test-all: test test-integration test-slow test-cluster

lock:
	tools/lock.sh

# the cluster tier (root): a one-node SLURM cluster, PostgreSQL and mlflow server, started and
# stopped by the tests themselves (docs/cluster.md); installs Debian's packages if missing
test-cluster: $(STAMP)
	$(BIN)/python -m pytest -q -m cluster tests/test_cluster.py tests/test_cluster_optuna.py tests/test_cluster_hygiene.py

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .venv-lowest runs/mlflow.db runs/mlartifacts runs/hydra runs/cache
