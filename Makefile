# ECL-Sim. Quickstart: `make demo`, `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo paper test test-slow scenes bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ecl demo --out runs/demo

paper: $(STAMP)
	$(BIN)/ecl paper --out runs/paper

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --durations=15

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow

scenes: $(STAMP)
	$(BIN)/ecl scenes generate --out scenes

bench: $(STAMP)
	$(BIN)/ecl bench scenes --json

clean:
	rm -rf runs
