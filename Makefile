# maglev-workbench: every target creates the virtual environment itself when it is missing.
# Stages write only under build/ (git-ignored).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BUILD  := build
QUICK  ?= 0

.PHONY: all venv test test-slow lint bench simulate report clean

all: report

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check workbench tests proofs
	$(VENV)/bin/ruff format --check workbench tests proofs
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -m "not slow" -q

# Slower checks: CI runs them too. Exit code 5 (none collected) is not a failure.
test-slow: $(STAMP)
	$(PY) -m pytest -m slow -q || test $$? -eq 5

bench: $(STAMP)
	$(PY) -m workbench.bench

$(BUILD)/simulate/pid_hover.npz: models/scenarios/pid_hover.toml $(STAMP) $(wildcard workbench/*.py)
	$(PY) -m workbench simulate models/scenarios/pid_hover.toml --out $(BUILD)/simulate/pid_hover

simulate: $(BUILD)/simulate/pid_hover.npz

report: simulate
	$(PY) -m workbench summary $(BUILD)/simulate/pid_hover.npz

clean:
	rm -rf $(BUILD)
