# facegen: every target sets itself up. On a fresh machine with python3 and make,
# `make workbench` and `make test` create .venv, install the project (again only when
# pyproject.toml changes), and then do their job.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PORT   ?= 8501

FLOORS := .venv-floors

.PHONY: workbench test test-fast test-load test-floors notebooks bench lint clean setup

setup: $(STAMP)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@# the warp's numba kernels compiled once now, into their disk cache (15-20 s), not while
	@# the first visitors of a fresh `make workbench` wait on their first expression
	$(BIN)/python -m facegen.tools.warm || echo "(the kernels compile at the first warp instead)"
	touch $(STAMP)

## make workbench: the browser workbench on the bundled default face (http://localhost:$(PORT))
workbench: $(STAMP)
	$(BIN)/streamlit run workbench/app.py --server.port $(PORT) --server.headless true \
		--browser.gatherUsageStats false

## make test: the whole suite (unit, accuracy on the synthetic set, workbench, notebooks, browser,
## and the short load run: three real browsers on one server at once, a reload and a restart)
test: $(STAMP)
	$(BIN)/python -m pytest -m "not load or short_load"

## make test-fast: everything but the slow tests (notebooks, browser, batch clusters), on
## every core (pytest-xdist)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow and not load" -n auto

## make test-load: every load test: several real browsers on one workbench server at once (the
## short run, the harness's own tests and the reload and restart walk, which make test runs
## too); see benchmarks/bench_load.py for the full figures
test-load: $(STAMP)
	$(BIN)/python -m pytest -m load

# the declared minimum of every direct dependency (uv's lowest-direct resolution: each
# package of pyproject.toml at its floor, theirs as the resolver finds), in a second venv
$(FLOORS)/.installed: pyproject.toml
	rm -rf $(FLOORS)
	$(PYTHON) -m venv $(FLOORS)
	$(FLOORS)/bin/python -m pip install --quiet uv
	$(FLOORS)/bin/uv pip install --quiet --python $(FLOORS)/bin/python \
		--resolution lowest-direct -e ".[dev]"
	touch $@

## make test-floors: the fast tests on the oldest versions pyproject.toml allows (.ci/run
## runs it after make test; .venv-floors/versions.txt lists what was installed). Its numba
## (an older version) keeps its compiled kernels in .venv-floors/numba-cache: in the
## package's __pycache__ it overwrote the kernels make setup compiled for .venv (numba drops
## a cache another version wrote), and the next warp there compiled again (12 s).
test-floors: $(FLOORS)/.installed
	$(FLOORS)/bin/python -m pip list --format=freeze > $(FLOORS)/versions.txt
	NUMBA_CACHE_DIR=$(abspath $(FLOORS))/numba-cache \
	  $(FLOORS)/bin/python -m pytest -m "not slow and not load" -q -p no:cacheprovider

$(VENV)/.notebooks: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,notebooks]"
	touch $(VENV)/.notebooks

## make notebooks: Jupyter Lab on the teaching notebooks
notebooks: $(VENV)/.notebooks
	$(BIN)/jupyter lab notebooks/ $$( [ "$$(id -u)" = 0 ] && echo --allow-root )

## make bench: side-by-side timings against the named anchors
bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

## make lint: ruff, and the import layers (import-linter contracts in pyproject.toml)
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) $(FLOORS) .pytest_cache .ruff_cache test-artifacts
