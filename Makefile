# make demo / make test: each creates .venv when missing and installs the project from its own files.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# Datasets the tests and benchmarks use are found by name through TEAMLOC_DATA; in a checkout
# with the development data beside it, point there (the installed package never looks there).
ifeq ($(origin TEAMLOC_DATA), undefined)
ifneq ($(wildcard ../shared/data),)
export TEAMLOC_DATA := $(abspath ../shared/data)
endif
endif

.PHONY: demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	-$(BIN)/rerun analytics disable >/dev/null 2>&1
	@touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/teamloc demo --out runs/demo

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf runs build *.egg-info
