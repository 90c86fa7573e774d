# Two commands: `make run` (end-to-end quickstart) and `make test`. Both self-install into .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: run test test-slow bench stress figures validation validation-walls experiments experiments-vessel pignatel breakup docs clean install

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,cluster]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/segdrop validate configs/quickstart.yaml
	$(BIN)/segdrop run configs/quickstart.yaml --runs-dir runs
	$(BIN)/segdrop analyze runs/quickstart
	$(BIN)/segdrop figures runs/quickstart
	@echo "trajectories: runs/quickstart/<case_id>/seed-<k>.nc; analysis: runs/quickstart/analysis.nc; figure: runs/quickstart/figures/summary.png"

# -n auto: the tests (and the kernels they compile on a fresh install) spread over every core;
# the tutorial notebooks (examples/, nbmake) and the docs build (tests/integration/test_docs.py) run with them
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist worksteal tests examples --nbmake

# the documentation site: sources assembled by segdrop/cli/docgen.py, built by mkdocs with warnings as errors
docs: $(STAMP)
	$(BIN)/python -m segdrop.cli.docgen
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	@echo "site: build/site/index.html"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist worksteal -m slow

bench: $(STAMP)
	mkdir -p bench
	$(BIN)/segdrop bench kernel --out bench
	$(BIN)/segdrop bench scaling --out bench
	$(BIN)/segdrop bench accuracy --out bench
	$(BIN)/segdrop bench contacts --out bench

THESIS_SWEEPS := uniform_re beta_sweep alpha_sweep sigma_sweep n0_contrast

figures: $(STAMP)
	@start=$$(date +%s); \
	for sweep in $(THESIS_SWEEPS); do \
	  $(BIN)/segdrop run configs/$$sweep.yaml --runs-dir runs || exit $$?; \
	  $(BIN)/segdrop analyze runs/$$sweep || exit $$?; \
	done; \
	$(BIN)/segdrop figures runs --thesis --out figures || exit $$?; \
	echo "make figures: $$(( $$(date +%s) - start )) s wall"

validation: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop validation --out . || exit $$?; \
	echo "make validation: $$(( $$(date +%s) - start )) s wall"

validation-walls: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop validation-walls --out . || exit $$?; \
	echo "make validation-walls: $$(( $$(date +%s) - start )) s wall"

validation-dense: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop validation-dense --out . || exit $$?; \
	echo "make validation-dense: $$(( $$(date +%s) - start )) s wall"

experiments: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop experiments --out . || exit $$?; \
	echo "make experiments: $$(( $$(date +%s) - start )) s wall"

experiments-vessel: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop experiments --vessel --out . || exit $$?; \
	echo "make experiments-vessel: $$(( $$(date +%s) - start )) s wall"

pignatel: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop experiments --pignatel --out . || exit $$?; \
	$(BIN)/segdrop experiments --breakup --out . || exit $$?; \
	echo "make pignatel: $$(( $$(date +%s) - start )) s wall"

breakup: $(STAMP)
	@start=$$(date +%s); $(BIN)/segdrop experiments --breakup --out . || exit $$?; \
	echo "make breakup: $$(( $$(date +%s) - start )) s wall"

stress: $(STAMP)
	mkdir -p bench
	$(BIN)/segdrop stress --full --out bench

clean:
	rm -rf runs/*/ build *.egg-info .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
