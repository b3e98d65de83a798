# SemiQuad Studio: `make studio` starts the studio, `make test` runs every test, `make lint` checks the code.
# `make docs` builds the documentation site into site/ (strict: a broken link or reference fails).
# Each creates the virtual environment (.venv) on first use: `make studio` installs the runtime dependencies
# only, `make test` and `make lint` add the test and lint tools, `make docs` the documentation tools. Every version comes from
# requirements/constraints.txt, so a fresh machine installs what CI was green with.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIN := -c requirements/constraints.txt
STAMP := $(VENV)/.installed-stamp
DEV_STAMP := $(VENV)/.installed-dev-stamp
DOCS_STAMP := $(VENV)/.installed-docs-stamp

.PHONY: setup setup-dev setup-docs studio test test-core test-all bench browser-deps lint docs docs-serve clean screenshot figures

$(STAMP): pyproject.toml requirements/constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet $(PIN) pip
	$(PY) -m pip install --quiet $(PIN) -e .
	touch $(STAMP)

$(DEV_STAMP): $(STAMP)
	$(PY) -m pip install --quiet $(PIN) -e '.[test]'
	touch $(DEV_STAMP)

$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet $(PIN) -e '.[docs]'
	touch $(DOCS_STAMP)

setup: $(STAMP)

setup-dev: $(DEV_STAMP)

setup-docs: $(DOCS_STAMP)

# Debian's chromium for the real-browser tests (never `playwright install`: it downloads a browser).
browser-deps:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; fi; \
	fi

studio: setup
	$(VENV)/bin/semiquad-studio $(ARGS)

# The whole suite but the research tests (`-m research`, the robust-gait searches' counts).
test: setup-dev browser-deps
	$(PY) -m pytest --durations=15

test-core: setup-dev
	$(PY) -m pytest -m "not browser and not research"

test-all: setup-dev browser-deps
	$(PY) -m pytest -m "" --durations=15

# ruff (pyflakes, pycodestyle, isort, bugbear, pyupgrade) and mypy; configured in pyproject.toml.
lint: setup-dev
	$(VENV)/bin/ruff check semiquad studio tests benchmarks scripts examples
	$(VENV)/bin/mypy semiquad studio

# The documentation site (mkdocs-material + mkdocstrings; mkdocs.yml): site/index.html. `make docs-serve`
# serves it with live reload at http://127.0.0.1:8000.
docs: setup-docs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

docs-serve: setup-docs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs serve

bench: setup-dev
	$(PY) -m benchmarks

figures: setup-dev
	$(VENV)/bin/semiquad figures figures-out

clean:
	rm -rf $(VENV) .pytest_cache build site *.egg-info
