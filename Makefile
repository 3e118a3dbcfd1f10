# velgain — the two commands a new user needs are `make run` and `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
OUT     ?= out
export MPLBACKEND ?= Agg

.PHONY: help env run test lint bench clean

help:  ## list the targets
	@grep -E '^[a-z]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 10

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

env: $(STAMP)  ## create the virtual environment (done by run/test when missing)

run: $(STAMP)  ## the main job on the shipped models: gains, Fig. 8 maps, sweeps, HDF5 in out/
	$(BIN)/python -m velgain_cli.demo $(OUT)

test: $(STAMP)  ## the whole test suite (what CI runs)
	$(BIN)/python -m pytest

lint: $(STAMP)  ## ruff
	$(BIN)/ruff check velgain_cli tests benchmarks

bench: $(STAMP)  ## benchmarks: per-point and whole-process figures
	$(BIN)/python benchmarks/bench_gains.py

clean:  ## remove the environment and outputs
	rm -rf $(VENV) $(OUT)
