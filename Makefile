PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast install lint bench clean

$(STAMP): pyproject.toml constraints.txt
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt torch==2.13.0
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev,marl]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/multiswipt run scenarios/large_area.yaml

# What CI runs: the lint first (seconds), then every test.
test: lint
	$(BIN)/python -m pytest tests

# The developer loop: the lint, then the tests not marked slow (the end-to-end ones are), on
# every core (pytest-xdist).
test-fast: lint
	$(BIN)/python -m pytest tests -m "not slow" -n auto

lint: $(STAMP)
	$(BIN)/ruff check multiswipt agents tests benchmarks
	$(BIN)/ruff format --check multiswipt agents tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_env.py
	$(BIN)/python benchmarks/bench_update.py

clean:
	rm -rf $(VENV) build *.egg-info
