# Two commands for a fresh machine with Python 3.11 and make:
#   make demo   install into .venv and reproduce the paper's case study into out/
#   make test   install into .venv (with the test extras) and run the test suite
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: demo test lint install bench pil mutation clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# the demo needs the library only; the tests add their extras (pytest, Dask, notebooks, ruff)
$(VENV)/.installed-core: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed-core

install: $(VENV)/.installed

demo: $(VENV)/.installed-core
	$(BIN)/adaptcomp reproduce --out out/

lint: install
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples

# the tests in parallel, one worker per core (pytest-xdist); `.venv/bin/python -m pytest` runs them in one process
test: lint
	$(BIN)/python -m pytest -q -n auto

bench: install
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	$(BIN)/python benchmarks/bench_case_study.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_one_run.py
	$(BIN)/python benchmarks/bench_overhead.py
	$(BIN)/python benchmarks/bench_cse.py
	$(BIN)/python benchmarks/bench_controller.py
	$(BIN)/python benchmarks/bench_vs_c.py
	$(BIN)/python benchmarks/bench_lanes.py --million --studies
	$(BIN)/python benchmarks/bench_speed.py --suite

# Processor in the loop: the exported controller on QEMU's Cortex-M3 and M4F (needs the Debian packages
# gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)
pil: install
	$(BIN)/python benchmarks/bench_pil.py

# Mutation testing of the mathematical core ([tool.mutmut] in pyproject.toml); slow, not part of CI.
# Writes mutation-report.txt: every mutant that survived, then the counts.
mutation: install
	$(BIN)/python -m pip install --quiet -e '.[test,mutation]'
	$(BIN)/mutmut run --max-children 2 || true
	$(BIN)/mutmut results > mutation-report.txt || true
	$(BIN)/mutmut export-cicd-stats && cat mutants/mutmut-cicd-stats.json >> mutation-report.txt
	@echo "survivors and counts: mutation-report.txt"

clean:
	rm -rf $(VENV) out build *.egg-info src/*.egg-info mutants mutation-report.txt
