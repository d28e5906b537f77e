# Two entry points: `make demo` (small car sweep with figures and a table) and `make test`;
# `make lint` checks the layers' import contract (pyproject.toml), as tests/test_layers.py does.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

# setuptools prints an information-only note ("Editable installation ... folders with
# the same name as your package") for any mapped package-dir (systems/, diagrams/).
$(BIN)/tlqr-drake: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	PYTHONWARNINGS='ignore:Editable installation' $(BIN)/pip install --quiet -e '.[test]'
	touch $@

.PHONY: demo test test-all lint bench
demo: $(BIN)/tlqr-drake
	$(BIN)/tlqr-drake sweep --scenario car --epsilons 0,0.1,0.2,0.4,0.7,1.0 --runs 10 --out results/car-demo --no-figures
	$(BIN)/tlqr-drake report results/car-demo

test: $(BIN)/tlqr-drake
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

test-all: $(BIN)/tlqr-drake
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -m "slow or not slow"

lint: $(BIN)/tlqr-drake
	$(BIN)/python tests/lint_layers.py

bench: $(BIN)/tlqr-drake
	$(BIN)/python bench/bench_planner.py
