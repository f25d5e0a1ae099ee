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

DOCS_STAMP := $(VENV)/.docs-installed

.PHONY: demo test test-all lint format bench browser docs clean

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
	$(BIN)/ruff check src tests benchmarks examples docs/*.py
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -n 2

test-all: $(STAMP) browser
	$(BIN)/ruff check src tests benchmarks examples docs/*.py
	$(BIN)/python -m pytest -q -n 2 -m ""

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples docs/*.py
	$(BIN)/lint-imports
	$(BIN)/ruff format --check src tests benchmarks examples docs/*.py

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks examples docs/*.py
	$(BIN)/ruff check --fix src tests benchmarks examples docs/*.py

# Debian's chromium + chromedriver for the animation tests (once; a no-op when present)
browser:
	bash .ci/install-browser

# The reference site (docs/conf.py): the guides of docs/, the examples and the API pages
# generated from the docstrings, into docs/_build/html. Sphinx, furo and MyST come from the
# `docs` extra, installed once beside `dev` (not in it: `make test` does not need them).
# Every build is a fresh one (-E: each page read again, so a warning anywhere is seen), and
# a warning is an error (-W; --keep-going: all of them are listed).
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet --no-compile -e ".[dev,docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/sphinx-build -E -W --keep-going -q -b html docs docs/_build/html
	@echo "docs/_build/html/index.html"

bench: $(STAMP)
	$(BIN)/rledctl bench

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache docs/_build docs/api
