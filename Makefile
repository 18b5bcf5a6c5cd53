# Two commands on a fresh machine: `make train` and `make test`.
# TORCH_SPEC overrides the torch requirement (default: the CPU build pinned for these machines).
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SITE ?= site

.PHONY: venv train test lint docs bench mutation figures notebooks clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

train: $(STAMP)
	$(PY) scripts/train.py

# TEST_JOBS: pytest-xdist workers (default: one per core; TEST_JOBS=0 runs the suite in this process).
TEST_JOBS ?= auto
test: lint
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --quiet --site-dir $(SITE)
	$(PY) -m pytest -n $(TEST_JOBS)

# Static checks only (no tests): ruff (lint, with the complexity limit, and format), the import-layer
# contracts (pyproject [tool.importlinter]) and mypy on the packages of pyproject [tool.mypy] `files`.
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(VENV)/bin/lint-imports
	$(PY) -m mypy

# The documentation site (mkdocs.yml, docs/) into $(SITE)/; --strict turns broken links into errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --site-dir $(SITE)

bench: $(STAMP)
	$(PY) scripts/bench_core.py

# Mutation testing of the physical model (src/dualgraph/physics/, all of it; config: pyproject [tool.mutmut]).
# Slow (hours on 2 cores), so not part of `make test`; results are cached in mutants/ and a rerun only tries
# the mutants not yet run. MUTANTS picks mutants by mutmut name glob, e.g.
# `make mutation MUTANTS='dualgraph.physics.timeline.*'` (a named mutant is always re-run). Then the score
# per module: scripts/mutation_score.py --survivors.
MUTATION_JOBS ?= $(shell nproc)
mutation: $(STAMP)
	$(VENV)/bin/mutmut run --max-children $(MUTATION_JOBS) $(MUTANTS)
	$(PY) scripts/mutation_score.py

# Redraw figures/*.png|pdf from results/ and figures/reduced/ from results/reduced/ (merges finished jobs
# first; never trains or evaluates; ~1 min).
figures: $(STAMP)
	MPLBACKEND=Agg $(PY) scripts/plot.py
	MPLBACKEND=Agg $(PY) scripts/plot.py --results results/reduced --figures figures/reduced

# Rewrite notebooks/*.ipynb from scripts/make_notebooks.py, execute each and save it with its outputs (~1 min).
notebooks: $(STAMP)
	MPLBACKEND=Agg $(PY) scripts/make_notebooks.py --execute

clean:
	rm -rf $(VENV)
