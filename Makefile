# Two commands do everything on a fresh machine: `make demo` and `make test`.
# `make setup` is idempotent: it reinstalls only when a pyproject.toml or constraints.txt changed.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_DIR ?= data/demo
# pytest workers: the suite is sized for 2 cores.
TEST_WORKERS ?= 2

.PHONY: setup test demo lint bench clean help

help:
	@echo "make demo   - set up and run the main job (generate a small physics dataset and describe it)"
	@echo "make test   - set up and run the whole test suite"
	@echo "make setup  - create .venv with the three packages (editable) and the test tools"
	@echo "make lint   - ruff"
	@echo "make bench  - run the benchmark scripts in bench/"

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt packages/trajgen/pyproject.toml packages/slgcm/pyproject.toml packages/gridstats/pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade "pip>=25.1"
	$(PY) -m pip install -q --disable-pip-version-check -c constraints.txt \
		-e packages/trajgen -e "packages/slgcm[sweeps]" -e packages/gridstats --group dev
	@touch $@

test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

demo: setup
	$(VENV)/bin/trajgen generate --out $(DEMO_DIR) --backend physics --shards 10 --per-shard 10 --workers 2 --seed 0
	$(VENV)/bin/trajgen info $(DEMO_DIR)

lint: setup
	$(VENV)/bin/ruff check packages tests bench

bench: setup
	@for f in bench/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
