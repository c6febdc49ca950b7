# Two commands do everything on a fresh machine: `make demo` and `make test`.
# `make setup` is idempotent: it reinstalls only when a pyproject.toml or constraints.txt changed.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_DIR ?= data/demo
DEMO_RUN ?= runs/demo
# the console scripts of the environment, for scripts/experiment.sh
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
# pytest workers: the suite is sized for 2 cores.
TEST_WORKERS ?= 2

.PHONY: setup test faults typecheck demo reproduce lint bench clean help

help:
	@echo "make demo   - set up and run the main job: physics dataset -> train (hex) -> export -> score -> report"
	@echo "make reproduce - the full study at paper scale (datasets of 100k trajectories; paper and fast presets)"
	@echo "make test   - set up and run the whole test suite (the fault-injection tests included)"
	@echo "make faults - only the fault-injection tests (docs/faults.md)"
	@echo "make setup  - create .venv with the four packages (editable) and the test tools"
	@echo "make lint   - ruff and mypy"
	@echo "make typecheck - mypy over the four packages (part of make test)"
	@echo "make bench  - run the benchmark scripts in bench/"

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt packages/trajgen/pyproject.toml packages/slgcm/pyproject.toml packages/gridstats/pyproject.toml \
		packages/gridnav/pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade "pip>=25.1"
	$(PY) -m pip install -q --disable-pip-version-check -c constraints.txt \
		-e packages/trajgen -e "packages/slgcm[sweeps]" -e packages/gridstats -e packages/gridnav --group dev
	@touch $@

test: setup typecheck
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

# kills during checkpoint saves, full disks (a small tmpfs where root may mount one), bit flips, malformed files,
# concurrent writers, signals: docs/faults.md
faults: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m faults

# The main job, resumable (a rerun reuses the dataset, the checkpoint and the scores): 3,200 physics trajectories,
# the hex preset (fast on 20-step windows) for 6,000 steps, then export, evaluation and the gridstats report on the
# 20-step windows of the eval trajectories. Every stage is bounded by a count, not a clock, so the same seed gives the
# same result on any host; sized to end within 15 minutes on a host twice as slow as the one measured
# (docs/results.md, the demo). Each stage's wall time is printed at the end.
demo: setup
	trajgen generate --out $(DEMO_DIR) --backend physics --shards 16 --per-shard 200 --workers 2 --seed 0 \
		--name husky-physics-demo
	WINDOW_STEPS=20 scripts/experiment.sh $(DEMO_DIR) $(DEMO_RUN) experiment=demo seed=0

# The study at paper scale (docs/results.md): both 100k-trajectory datasets, the fast preset on each (3 seeds),
# and the paper preset on the physics data. Every stage skips what is already there; run times: docs/results.md.
REPRO_SEEDS ?= 0 1 2
reproduce: setup
	trajgen generate --out data/husky-physics-100k --backend physics --shards 100 --per-shard 1000 --workers 2 --seed 0 \
		--name husky-physics-100k
	trajgen generate --out data/husky-kinematic-100k --backend kinematic --shards 100 --per-shard 1000 --workers 2 --seed 0 \
		--name husky-kinematic-100k
	for s in $(REPRO_SEEDS); do \
		scripts/experiment.sh data/husky-physics-100k runs/reproduce/fast-physics-s$$s experiment=fast seed=$$s || exit 1; \
		scripts/experiment.sh data/husky-kinematic-100k runs/reproduce/fast-kinematic-s$$s experiment=fast seed=$$s || exit 1; \
	done
	scripts/experiment.sh data/husky-physics-100k runs/reproduce/paper-physics-s0 experiment=paper seed=0

# static types (the settings are in pyproject.toml's [tool.mypy]); about a minute on a fresh clone, most of it
# spent reading torch's annotations once into .mypy_cache
typecheck: setup
	$(VENV)/bin/mypy

lint: setup typecheck
	$(VENV)/bin/ruff check packages tests bench

bench: setup
	@for f in bench/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
