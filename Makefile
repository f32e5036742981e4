# maglev-workbench: every target creates the virtual environment itself when it is missing.
# Stages write only under build/ (git-ignored); each is a file target with its real inputs, so a second
# `make report` with nothing changed does no work and a changed model file reruns only its dependants.
# Each stage runs through the stage runner: its output goes to $(B)/logs/<stage>.log (warnings counted into
# <stage>.json, which the report states), the console gets one line per stage. `make BUILD=DIR` builds
# elsewhere (the determinism test builds twice into temporary directories); `make -j2 report` works.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BUILD  := build
QUICK  ?= 0
ifeq ($(QUICK),1)
  QFLAG := --quick
  B     := $(BUILD)/quick
else
  QFLAG :=
  B     := $(BUILD)
endif

# Every module at every depth of the package (the layers are subpackages, the atlas a package of its own).
SRC    := $(shell find workbench -name '*.py' -not -path '*/builtin/*')
# Threaded BLAS on the stages' small matrices only fights over the two cores: one thread each.
export OPENBLAS_NUM_THREADS := 1
FLOTOR := models/flotor.toml
# The stage runner: `$(RUN) NAME LOG -- CMD...` (workbench/report/stage_runner.py).
RUN    := $(PY) -m workbench.report.stage_runner
LOGS   := $(B)/logs

.PHONY: all venv deps test test-slow test-build lint bench simulate identify estimators rcc verify atlas guarantee codegen engine bench-lite report clean

all: report

# The report needs the runtime dependencies only; the tests add the dev extra (pytest, Hypothesis, ruff, mypy)
# on top, so a fresh `make report` does not install the test tools.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e .
	touch $(STAMP)

DEVSTAMP := $(VENV)/.installed-dev
$(DEVSTAMP): $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(DEVSTAMP)

venv: $(DEVSTAMP)

# System tools some checks use (headless Chromium and poppler's pdfinfo/pdftoppm for the report and its PDF,
# cross compiler, valgrind, clang).
# Needs root and apt; CI calls it. Without them those tests skip with the reason.
deps:
	@if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    chromium poppler-utils gcc-arm-none-eabi libnewlib-arm-none-eabi valgrind clang \
	    qemu-system-arm cppcheck cmake pkg-config libclang-rt-dev >/dev/null; \
	else echo "make deps: needs root and apt-get; skipping system tools"; fi

lint: $(DEVSTAMP)
	$(VENV)/bin/ruff check workbench tests proofs
	$(VENV)/bin/ruff format --check workbench tests proofs
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -m "not slow" -q

# Slower checks: CI runs them too. Exit code 5 (none collected) is not a failure.
test-slow: $(DEVSTAMP)
	$(PY) -m pytest -m "slow and not build" -q || test $$? -eq 5

# Two QUICK=1 builds of the whole report compared section by section (determinism): 10+ minutes, not in CI.
test-build: $(DEVSTAMP)
	$(PY) -m pytest -m build -q -s

# Drake (a peer for side-by-side timings) is an optional extra installed only for the benchmarks.
PEERS := $(VENV)/.peers
$(PEERS): $(DEVSTAMP)
	$(PY) -m pip install --quiet -e '.[dev,peers]' || echo "make bench: drake==1.51.1 unavailable; peer columns will be empty"
	touch $(PEERS)

bench: $(STAMP) $(PEERS)
	$(PY) -m workbench.bench

# ---- stages -------------------------------------------------------------------------------------------

$(B)/simulate/pid_hover.npz: models/scenarios/pid_hover.toml models/sensors/thesis.toml $(FLOTOR) $(SRC) $(STAMP)
	@$(RUN) simulate $(LOGS)/simulate.log -- \
	  $(PY) -m workbench simulate models/scenarios/pid_hover.toml --out $(B)/simulate/pid_hover --no-csv

$(B)/flotor/section.json: $(B)/simulate/pid_hover.npz models/actuation.toml
	@$(RUN) flotor $(LOGS)/flotor.log -- $(PY) -m workbench.studies.flotor $< models/scenarios/pid_hover.toml $(B)/flotor

simulate: $(B)/flotor/section.json

$(B)/bench/section.json: $(SRC) $(STAMP)
	@$(RUN) bench $(LOGS)/bench.log -- $(PY) -m workbench.bench simulate --section $(B)/bench

bench-lite: $(B)/bench/section.json

$(B)/identification/section.json: models/scenarios/identification_flotor.toml \
		$(wildcard models/configurations/*.toml) models/reference/table_2_8.toml $(FLOTOR) \
		models/actuation.toml $(SRC) $(STAMP)
	@$(RUN) identification $(LOGS)/identification.log -- $(PY) -m workbench identify --study $(B)/identification $(QFLAG)

identify: $(B)/identification/section.json

$(B)/estimators/section.json: models/observers.toml $(wildcard models/scenarios/estimator_*.toml) \
		models/sensors/thesis.toml models/simulation_flotor.toml $(SRC) $(STAMP)
	@$(RUN) estimators $(LOGS)/estimators.log -- $(PY) -m workbench.studies.estimators $(B)/estimators $(QFLAG)

estimators: $(B)/estimators/section.json

$(B)/proofs/section.json: $(wildcard proofs/*.py) models/observers.toml $(SRC) $(STAMP)
	@$(RUN) proofs $(LOGS)/proofs.log -- $(PY) -m workbench verify --out $(B)/proofs

verify: $(B)/proofs/section.json

$(B)/rcc/section.json: $(wildcard models/control/*.toml) models/observers.toml models/sensors/thesis.toml \
		models/actuation.toml $(FLOTOR) $(SRC) $(STAMP)
	@$(RUN) rcc $(LOGS)/rcc.log -- $(PY) -m workbench.studies.rcc $(B)/rcc $(QFLAG)

rcc: $(B)/rcc/section.json

# The atlas writes into its own directory, so `make -j2` runs it beside `verify` without sharing one.
$(B)/atlas/atlas_section/section.json: $(SRC) $(STAMP)
	@$(RUN) atlas $(LOGS)/atlas.log -- $(PY) -m workbench.studies.atlas $(B)/atlas $(QFLAG)

atlas: $(B)/atlas/atlas_section/section.json

$(B)/codegen/section.json: $(wildcard models/codegen*.toml) models/scenarios/codegen_rcc_hover.toml \
		$(wildcard models/control/*.toml) models/observers.toml models/actuation.toml $(FLOTOR) \
		$(wildcard workbench/codegen/templates/*) $(SRC) $(STAMP)
	@$(RUN) codegen $(LOGS)/codegen.log -- $(PY) -m workbench codegen models/codegen.toml --out $(B)/codegen $(QFLAG)

codegen: $(B)/codegen/section.json

# The verification engine on the literature suite, beside Drake when pydrake is installed (make bench installs
# it; make report does not, and the section then says so).
$(B)/engine/section.json: $(wildcard models/systems/*.toml) $(wildcard tests/lyapunov_reference/*.py) \
		$(SRC) $(STAMP)
	@$(RUN) engine $(LOGS)/engine.log -- $(PY) -m workbench.studies.engine $(B)/engine $(QFLAG)

engine: $(B)/engine/section.json

# The real flotor's guarantee: the torque estimator certified for every torque direction in physical units,
# the 500 Hz loop, a moving body, the gain family (workbench.studies.guarantee).
$(B)/guarantee/section.json: models/flotor.toml models/simulation_flotor.toml models/observers.toml \
		models/actuation.toml models/sensors/thesis.toml $(SRC) $(STAMP)
	@$(RUN) guarantee $(LOGS)/guarantee.log -- $(PY) -m workbench.studies.guarantee $(B)/guarantee $(QFLAG)

guarantee: $(B)/guarantee/section.json

SECTIONS := $(B)/flotor/section.json $(B)/identification/section.json $(B)/estimators/section.json \
	$(B)/rcc/section.json $(B)/proofs/section.json $(B)/atlas/atlas_section/section.json \
	$(B)/guarantee/section.json \
	$(B)/codegen/section.json $(B)/engine/section.json $(B)/bench/section.json

# The render step checks the page in headless Chromium, takes a screenshot and prints report.pdf (page count in
# report.pdf.json beside it); without Chromium it prints one skip line and succeeds.
$(B)/report/report.html: $(SECTIONS) $(SRC)
	@$(RUN) report $(LOGS)/report.log -- $(PY) -m workbench.report $(B) $(B)/report $(QFLAG)
	@$(PY) -m workbench.report.render $(B)/report/report.html $(B)/report/screenshot.png \
	  --pdf $(B)/report/report.pdf --if-available

report: $(B)/report/report.html

clean:
	rm -rf $(BUILD)
