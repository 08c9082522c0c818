# ECL-Sim. Quickstart: `make demo`, `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

LOCK := requirements.lock

.PHONY: demo paper test test-slow test-one-thread scenes bench clean lock

# Every dependency at the exact version of $(LOCK) (pip's constraints file).
$(STAMP): pyproject.toml $(LOCK)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c $(LOCK) pip
	$(BIN)/python -m pip install -q -c $(LOCK) torch==2.13.0
	$(BIN)/python -m pip install -q -c $(LOCK) -e '.[dev]'
	touch $(STAMP)

# Rewrite the lock from what the venv holds (after changing a dependency in pyproject.toml).
lock: $(STAMP)
	{ sed -n '/^#/p' $(LOCK); echo "pip==$$($(BIN)/python -m pip --version | cut -d' ' -f2)"; \
	  $(BIN)/python -m pip freeze --exclude-editable | grep -v '^pip=='; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)

demo: $(STAMP)
	$(BIN)/ecl demo --out runs/demo

paper: $(STAMP)
	$(BIN)/ecl paper --out runs/paper

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --durations=15

# The suite with torch on one thread, as a 1-core machine runs it.
test-one-thread: $(STAMP)
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow

scenes: $(STAMP)
	$(BIN)/ecl scenes generate --out scenes

bench: $(STAMP)
	$(BIN)/ecl bench scenes --json

clean:
	rm -rf runs
