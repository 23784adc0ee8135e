# elsa-hitl: the two set-up commands of the README are `make all` and `make test`.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# uv installs the pinned wheels of requirements.lock in parallel (25 s, bytecode included,
# against pip's 116 s in a fresh venv without a cache, the same wheels); --native-tls: the system's certificates, as
# pip uses them. --compile-bytecode, as pip does: without it the stage that first imports a
# module compiles it, and in such a process the constrained layout of Figure 5.1 came out
# different in the last bits (seen: one SVG clip id, a hash of the clip box, renamed), so an
# executed notebook no longer matched the committed dvc.lock. uv does not read pip's
# configuration: behind a package mirror set in pip.conf, `make INSTALLER=pip all` installs the
# same pins with pip.
UV := uv==0.13.15
INSTALLER ?= uv
ifeq ($(INSTALLER),pip)
INSTALL_TOOLS := "pip>=24"
PIP_INSTALL := $(BIN)/python -m pip install --quiet
else
INSTALL_TOOLS := "pip>=24" "$(UV)"
PIP_INSTALL := $(BIN)/uv pip install --quiet --native-tls --compile-bytecode --python $(BIN)/python
endif

.PHONY: help all install repro book test lint format bench check-book clean

help:  ## list the targets
	@awk -F':.*## ' '/^[a-z-]+:.*## /{printf "  make %-11s %s\n", $$1, $$2}' $(MAKEFILE_LIST)

all: repro  ## install, then run the whole DAG to the rendered book

$(STAMP): requirements.lock pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) on PATH (or: make PYTHON=/path/to/python3.11)"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade $(INSTALL_TOOLS)
	$(PIP_INSTALL) -r requirements.lock
	$(PIP_INSTALL) --no-deps -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (elsa-hitl)" >/dev/null
	touch $(STAMP)

install: $(STAMP)  ## create .venv from requirements.lock (and the package, editable)

repro: $(STAMP)  ## dvc repro with the project's environment first on PATH
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro
	@echo "Book: file://$(CURDIR)/book/_build/html/index.html"

book: $(STAMP)  ## render the book from the executed notebooks (runs what it needs first)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro book
	@echo "Book: file://$(CURDIR)/book/_build/html/index.html"

lint: $(STAMP)  ## ruff (lint + format check), mypy --strict, import contracts, dvc.yaml deps
	$(BIN)/ruff check src tests scripts benchmarks
	$(BIN)/ruff format --check src tests scripts benchmarks
	$(BIN)/mypy
	$(BIN)/lint-imports
	$(BIN)/python scripts/sync_pipeline.py --check

format: $(STAMP)  ## apply ruff's fixes and formatting
	$(BIN)/ruff check --fix src tests scripts benchmarks
	$(BIN)/ruff format src tests scripts benchmarks

test: $(STAMP) lint  ## install, lint, type-check and run every test (notebooks and DAG included)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest

bench: $(STAMP)  ## every benchmark in benchmarks/ (prints its figures)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_acquire.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_environment.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_extract.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_opi.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_validate.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_ablation.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_closed_loop.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_deployment.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_repro.py
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python benchmarks/bench_stage_overhead.py

check-book: $(STAMP)  ## open the built book in headless Chromium and check every page
	$(BIN)/python scripts/check_book.py book/_build/html

clean:  ## remove the rendered book, executed notebooks and raw data
	rm -rf book/_build book/executed/*.ipynb data/raw
