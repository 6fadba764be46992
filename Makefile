# Quick start:  make run   (set up, then the paper's study in simulation -> runs/mlflow.db)
#               make test  (set up, then the test suite)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run paper test test-all test-cluster bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test,cluster]"
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/tbexp -m case=case1,case2,case3

paper: $(STAMP)
	$(BIN)/tbexp paper

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m ""

# the cluster tier (root): a one-node SLURM cluster, PostgreSQL and mlflow server, started and
# stopped by the tests themselves (docs/cluster.md); installs Debian's packages if missing
test-cluster: $(STAMP)
	$(BIN)/python -m pytest -q -m cluster tests/test_cluster.py tests/test_cluster_optuna.py tests/test_cluster_hygiene.py

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) runs/mlflow.db runs/mlartifacts runs/hydra runs/cache
