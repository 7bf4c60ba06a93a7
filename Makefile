# Two commands do all set-up on a fresh machine that has only python3:
#   make run   -> .venv with mavnav, then `mavnav sitl` (default scenario, MAVLink to udpout:127.0.0.1:14550)
#   make test  -> .venv with mavnav[dev], then ruff and pytest
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
ARGS ?=

.PHONY: run test soak lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $@

$(VENV)/.installed-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $@ $(VENV)/.installed-run

run: $(VENV)/.installed-run
	$(BIN)/mavnav sitl $(ARGS)

lint: $(VENV)/.installed-dev
	$(BIN)/ruff check .

test: lint
	$(BIN)/python -m pytest

soak: $(VENV)/.installed-dev
	$(BIN)/python -m pytest -m soak -o addopts=-q

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
