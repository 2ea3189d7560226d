# MagGuide: every target creates or reuses .venv by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RUNTIME := $(VENV)/.runtime
OUT    ?= out/demo

.PHONY: demo test bench lint format docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# The package and what it needs to run (the demo); the development tools on top (the rest).
# numpy and numba first: the step kernels compile into numba's cache (magguide.sim.warm,
# ~10 s) while pip installs the other dependencies (~30 s).
$(RUNTIME): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet "numpy>=1.26" "numba>=0.59"
	{ PYTHONPATH=src $(BIN)/python -m magguide.sim.warm digital > $(VENV)/warm.log 2>&1 & } ; \
	  $(BIN)/python -m pip install --quiet -e . ; s=$$? ; wait ; exit $$s
	touch $(RUNTIME)

$(STAMP): $(RUNTIME) pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(RUNTIME)
	$(BIN)/magguide linearize
	$(BIN)/magguide simulate wall-impact --out $(OUT)
	$(BIN)/magguide plot magnet -o $(OUT)/magnet.png
	@echo "Figures of the paper's wall impact (Fig. 6: deviations.png; gaps, currents, voltages) and metrics.json are in $(OUT)/"

# on both cores (pytest-xdist): the session start compiles the kernels once, the workers
# load them from numba's cache
test: $(STAMP)
	$(BIN)/python -m pytest -n 2

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks examples
	$(BIN)/ruff check --fix src tests benchmarks examples

DOCS_STAMP := $(VENV)/.docs-installed

$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev,docs]"
	touch $(DOCS_STAMP)

# Sphinx, warnings as errors; the configuration and CLI references are generated at build time.
docs: $(STAMP) $(DOCS_STAMP)
	$(BIN)/python -m sphinx -E -W --keep-going -b html docs build/docs/html

clean:
	rm -rf $(VENV) out build *.egg-info src/*.egg-info .pytest_cache
