# Every target bootstraps itself: a fresh machine needs only python3 (3.11+) and make.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.crosslight-installed
DEMO_OUT ?= demo-results

.PHONY: demo test lint typecheck unit integration benchmark bytecode compile clean

$(STAMP): pyproject.toml setup.py
	@echo "Setting up $(VENV): crosslight and its dependencies from PyPI (SUMO, numpy, pandas,"
	@echo "matplotlib, ...; about 2 minutes the first time, pip is quiet meanwhile)"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,resco,rl,ray]"
	$(MAKE) --no-print-directory compile
	$(MAKE) --no-print-directory bytecode
	touch $(STAMP)
	@echo "$(VENV) ready: $(BIN)/crosslight"

## make demo: the paper's experiment on the built-in grid (8 controllers, 3 ped rates)
demo: $(STAMP)
	$(BIN)/crosslight compare --scenario grid --preset demo --out $(DEMO_OUT)

## make test: ruff, mypy and the whole test suite (unit, property, integration on real SUMO),
## one pytest process per core (a test file stays in one process: its fixtures are built once)
TEST_JOBS ?= auto
PYTEST := $(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadfile
test: lint typecheck
	$(PYTEST) -m "not benchmark and not alone" -q
	$(BIN)/python -m pytest -p no:xdist -m "alone and not benchmark" -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(PYTEST) tests/unit tests/property -q

integration: $(STAMP)
	$(PYTEST) tests/integration -q

## make compile: the modules every simulated step runs (crosslight/_native.py) compiled with
## mypyc into C extensions beside their sources (about 5 minutes); they run only while they
## match their sources, so an edited module runs as Python until the next make compile
compile:
	@echo "Compiling crosslight's per-step modules with mypyc (about 5 minutes)"
	$(BIN)/python -m pip install --quiet "setuptools>=77"
	CROSSLIGHT_COMPILE=1 $(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e . \
		|| echo "crosslight: compiling failed; it runs as pure Python (the same results, slower)"
	@$(BIN)/python -c "import crosslight; print('crosslight: %d compiled modules in use' % len(crosslight.COMPILED_IN_USE))"

## make bytecode: compile src/ once, as pip does for a wheel (an editable install is not
## compiled, and with PYTHONDONTWRITEBYTECODE set every start compiles it again: ~0.15 s)
bytecode:
	$(BIN)/python -m compileall -q src

## make benchmark: wall time and memory against plain sumo on ingolstadt21, cologne8 and the grid, and maql's training day against sumo-rl's QL loop (docs/benchmarks.md)
benchmark: $(STAMP)
	$(BIN)/python benchmarks/bench_run.py
	$(BIN)/python benchmarks/bench_learner.py

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache $(DEMO_OUT) build
	find src -name '*.so' -delete
	rm -f src/crosslight/_compiled.json
