# The two commands a newcomer runs: `make demo` and `make test`.
# Each creates .venv when missing and installs the project into it first.
PYTHON ?= python3
# Bytecode is cached (src/, tests/ __pycache__, git-ignored) even where the environment says
# PYTHONDONTWRITEBYTECODE: else every process — each test worker, each `rledctl` a test
# starts — compiles the project's ~200 modules again (measured: collection 3.5 → 1.8 s).
unexport PYTHONDONTWRITEBYTECODE
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-all lint format bench browser clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# --no-compile: Python writes the bytecode of what is imported when it is first imported,
# instead of pip compiling every installed module up front (measured: 86 → 62 s install)
$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --no-compile -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/rledctl regressor two_link --check
	$(BIN)/rledctl simulate --out out/two_link_paper --force

test: $(STAMP) browser
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -n 2

test-all: $(STAMP) browser
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q -n 2 -m ""

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports
	$(BIN)/ruff format --check src tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

# Debian's chromium + chromedriver for the animation tests (once; a no-op when present)
browser:
	bash .ci/install-browser

bench: $(STAMP)
	$(BIN)/rledctl bench

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache
