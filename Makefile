# Impression: `make serve` runs OctoPrint with the plugin, `make test` runs the whole suite.
# Both set everything up on first use (venv, OctoPrint, the plugin in develop mode, Chromium)
# and are fast the second time (a stamp file records the installed state).

SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.impression-installed
BASEDIR ?= .basedir
HOST ?= 127.0.0.1
PORT ?= 5000
LOCALES ?= $(sort de $(patsubst translations/%/LC_MESSAGES,%,$(wildcard translations/*/LC_MESSAGES)))
PYTEST_ARGS ?=
# pytest-xdist workers of the main run (scripts/test_suite.sh; 1: no xdist).
TEST_JOBS ?= 2
CHROMIUM ?= /usr/bin/chromium

# OctoPrint refuses to run as root unless told that we know what we are doing.
ROOT_FLAG := $(shell [ "$$(id -u)" = 0 ] && echo --iknowwhatimdoing)
VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' pyproject.toml)

.PHONY: help venv serve test lint format bench clean distclean chromium firmware-tools \
        babel-extract babel-update babel-compile versions pythons pi-check

help:
	@echo "make serve          OctoPrint + plugin on http://$(HOST):$(PORT) (Ctrl-C stops it)"
	@echo "make test           lint + the whole test suite (real OctoPrint, real Chromium)"
	@echo "make versions       the other Pythons and the oldest dependencies (part of make test;"
	@echo "                    OCTOPRINT2=yes adds the server and browser suites on OctoPrint 2.0)"
	@echo "make pi-check       the plugin in a Debian bookworm arm64 root under qemu (slow; not in make test)"
	@echo "make lint | format  ruff check / ruff format"
	@echo "make bench          run the benchmarks"
	@echo "make babel-extract | babel-update | babel-compile   translations"
	@echo "make clean | distclean"

# --- environment -----------------------------------------------------------------------------

$(BIN)/python:
	@scripts/ensure_venv.sh "$(PYTHON)" "$(VENV)"

# Reinstall when the packaging metadata changes.  Build isolation needs the package index for
# setuptools; without it, fall back to the venv's own setuptools.
$(STAMP): pyproject.toml setup.py constraints/main.txt | $(BIN)/python
	@scripts/ensure_venv.sh "$(PYTHON)" "$(VENV)"
	scripts/pip_install.sh "$(VENV)" -q -c constraints/main.txt -e '.[test]' \
	  || $(BIN)/python -m pip install -q --no-build-isolation -c constraints/main.txt -e '.[test]'
	@touch $@

venv: $(STAMP)

# The other Pythons the package claims, and its oldest dependencies (docs/ci.md): one venv
# each under $(VENV)/, found by scripts/find_python.sh (pyenv, PATH, uv).
EXTRA_PYTHONS ?= 3.9 3.10 3.12 3.13
EXTRA_STAMPS := $(foreach v,$(EXTRA_PYTHONS),$(VENV)/py$(v)/.impression-installed) \
                $(VENV)/lower-bounds/.impression-installed
# The server and browser suites on OctoPrint 2.0 (constraints/octoprint-2.0.txt, Python
# $(OCTOPRINT2_PYTHON)) as one more version run: OCTOPRINT2=yes (docs/ci.md).
OCTOPRINT2 ?= yes
OCTOPRINT2_PYTHON ?= 3.11
ifeq ($(OCTOPRINT2),yes)
EXTRA_STAMPS += $(VENV)/octoprint2/.impression-installed
VERSION_ENV := OCTOPRINT2_VENV=$(VENV)/octoprint2
endif

$(VENV)/py%/.impression-installed: pyproject.toml setup.py | $(BIN)/python
	@scripts/extra_venv.sh $* $(VENV)/py$*
	@touch $@

$(VENV)/lower-bounds/.impression-installed: pyproject.toml setup.py constraints/lower-bounds.txt | $(BIN)/python
	@scripts/extra_venv.sh 3.9 $(VENV)/lower-bounds constraints/lower-bounds.txt
	@touch $@

$(VENV)/octoprint2/.impression-installed: pyproject.toml setup.py constraints/octoprint-2.0.txt | $(BIN)/python
	@scripts/extra_venv.sh $(OCTOPRINT2_PYTHON) $(VENV)/octoprint2 constraints/octoprint-2.0.txt
	@touch $@

chromium:
	@if [ ! -x "$(CHROMIUM)" ]; then scripts/apt_install.sh chromium; fi

# tests/firmware build real Marlin from ../shared/firmware/marlin (when it is there) with these.
MARLIN_DIR ?= ../shared/firmware/marlin
firmware-tools:
	@if [ -f "$(MARLIN_DIR)/build.sh" ]; then missing=; \
	  for t in g++ make patch; do command -v $$t >/dev/null 2>&1 || missing="$$missing $$t"; done; \
	  if [ -n "$$missing" ]; then scripts/apt_install.sh g++ make patch; fi; fi

# --- the two commands ------------------------------------------------------------------------

serve: $(STAMP)
	@$(BIN)/python scripts/prepare_basedir.py "$(BASEDIR)"
	@echo ">> OctoPrint on http://$(HOST):$(PORT) -- Ctrl-C stops it"
	$(BIN)/octoprint serve --basedir "$(BASEDIR)" --host $(HOST) --port $(PORT) $(ROOT_FLAG)

# Where the version runs go (docs/ci.md); the venvs are made before the suite either way.
# Both no (the default): two at a time after the whole suite.  VERSIONS_BESIDE_MAIN=yes: one
# at a time beside the main suite's first part, whose two workers leave about a core idle
# while they wait on OctoPrint, Chromium and the workers (off: beside it, a timing-bound
# OctoPrint 2.0 print test failed once); VERSIONS_BESIDE_FIRMWARE=yes: beside the firmware
# tests instead.
VERSIONS_BESIDE_MAIN ?= no
VERSIONS_BESIDE_FIRMWARE ?= no
VERSIONS_CMD := $(VERSION_ENV) VERSION_JOBS=1 scripts/version_runs.sh $(VENV) $(EXTRA_PYTHONS)
ifeq ($(VERSIONS_BESIDE_FIRMWARE),yes)
BESIDE_ENV := BESIDE_FIRMWARE="$(VERSIONS_CMD)"
VERSIONS_AFTER := no
else ifeq ($(VERSIONS_BESIDE_MAIN),yes)
BESIDE_ENV := BESIDE_MAIN="$(VERSIONS_CMD)"
VERSIONS_AFTER := no
else
VERSIONS_AFTER := yes
endif

test: $(STAMP) chromium firmware-tools $(EXTRA_STAMPS)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	@$(BESIDE_ENV) scripts/test_suite.sh $(BIN)/python $(TEST_JOBS) $(PYTEST_ARGS)
	@if [ "$(VERSIONS_AFTER)" = yes ]; then $(MAKE) --no-print-directory versions; fi

versions: $(EXTRA_STAMPS)
	@$(VERSION_ENV) scripts/version_runs.sh $(VENV) $(EXTRA_PYTHONS)

# Each interpreter versions needs, or a clear error (.ci/run asks before the long main suite).
pythons:
	@for v in $(EXTRA_PYTHONS); do printf '>> Python %s: ' $$v; scripts/find_python.sh $$v || exit 1; done

pi-check: $(STAMP)
	scripts/pi_check.sh

# --- tooling ---------------------------------------------------------------------------------

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(STAMP)
	@if [ -f benchmarks/run.py ]; then \
	  $(BIN)/python benchmarks/run.py; \
	else \
	  found=; for f in benchmarks/bench_*.py; do \
	    [ -f "$$f" ] || continue; found=1; echo ">> $$f"; $(BIN)/python "$$f" || exit $$?; \
	  done; \
	  [ -n "$$found" ] || echo "no benchmarks in benchmarks/"; \
	fi

# --- translations ----------------------------------------------------------------------------
# Sources: translations/messages.pot and translations/<locale>/LC_MESSAGES/messages.po (edit
# these).  babel-compile writes the shipped catalogs into octoprint_impression/translations/.

babel-extract: $(STAMP)
	$(BIN)/pybabel extract -F babel.cfg -k lazy_gettext --sort-by-file --width=100 \
	  --project=OctoPrint-Impression --version="$(VERSION)" \
	  --copyright-holder="Impression developers" --msgid-bugs-address="" \
	  -o translations/messages.pot octoprint_impression

babel-update: babel-extract
	@for l in $(LOCALES); do \
	  if [ -f translations/$$l/LC_MESSAGES/messages.po ]; then \
	    $(BIN)/pybabel update -i translations/messages.pot -d translations -l $$l --width=100 || exit $$?; \
	  else \
	    $(BIN)/pybabel init -i translations/messages.pot -d translations -l $$l --width=100 || exit $$?; \
	  fi; \
	done

babel-compile: $(STAMP)
	$(BIN)/python scripts/compile_translations.py

# --- cleaning --------------------------------------------------------------------------------

clean:
	rm -rf build dist *.egg-info test-artifacts .pytest_cache .ruff_cache .hypothesis benchmarks/out
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# Also the venv and the `make serve` basedir (its users, uploads and settings).
distclean: clean
	rm -rf $(VENV) $(BASEDIR)
