# linkedftc — fault-tolerant control of two linked 2WD robots (Ma et al., AMCS 2017).
#
# Two commands set up a fresh machine (Python 3.11, make and a C compiler):
#   make demo    create the environment if needed, then run the paper's scenario
#   make test    run the test suite (includes the freshness check of generated/)
# `make help` lists every target.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
export PYTHONHASHSEED ?= 0

.PHONY: help venv demo test test-slow generate check-generated verify lint bench bench-chains wheel clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | expand -t 18

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[derive,test,dask]"
	@touch $@

venv: $(STAMP)  ## create/update the virtual environment in .venv

demo: $(STAMP)  ## the paper's scenario (Section 4.1) with its figures, then with the memory monitor
	$(PY) -m linkedftc simulate paper --out runs/paper --force
	$(PY) -m linkedftc simulate paper --monitor memory --out runs/paper-memory --force
	@echo "figures: runs/paper/fig*.png and runs/paper-memory/fig*.png"

# Test processes (pytest-xdist; each test file stays in one process, so its module fixtures are
# built once): 2, CI's cores, halves the default run here (docs/choices.md). TEST_WORKERS=0: one process.
TEST_WORKERS ?= 2

test: $(STAMP)  ## the default test run (fast; slow tests excluded)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile

test-slow: $(STAMP)  ## only the tests marked slow
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile -m slow

generate: $(STAMP)  ## derive both models and rewrite generated/
	$(PY) -m linkedftc derive

check-generated: $(STAMP)  ## fail if generated/ is stale with respect to derivation/
	$(PY) -m linkedftc derive --check

verify: $(STAMP)  ## the verification report of the paper's equations
	$(PY) -m linkedftc verify

lint: $(STAMP)  ## ruff over the whole tree, mypy over src/ (strict where pyproject.toml says)
	$(PY) -m ruff check derivation src tests
	$(PY) -m mypy src/linkedftc

bench: $(STAMP)  ## speed: compiled loop vs the NumPy baseline, sweeps, animation, exported controller, diagnosis
	$(PY) benchmarks/bench_simulate.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_animate.py
	$(PY) benchmarks/bench_export.py
	$(PY) benchmarks/bench_diagnose.py
	$(PY) benchmarks/bench_chain_scaling.py 2,5,10

bench-chains: $(STAMP)  ## growth with N = 1..10: derive seconds (wall, CPU), step operations, steps/s (minutes)
	$(PY) benchmarks/bench_chain_scaling.py 10

wheel:  ## build the wheel (runtime, linkedftc.derivation, generated/) into dist/
	rm -rf build
	$(PYTHON) -m pip wheel . --no-deps --wheel-dir dist
	@ls dist/linkedftc-*.whl

clean:  ## remove the environment and caches (not generated/)
	rm -rf $(VENV) .pytest_cache build dist *.egg-info src/*.egg-info
