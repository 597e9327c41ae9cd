# Set-up is part of every target: the virtual environment is created and the package
# installed on first use (and re-installed when pyproject.toml changes).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: demo test test-all test-fast lint docs bench install clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/jaxtraj plan --world random_columns --method psem --guess position --json $(OUT)/demo_random_columns.json --plot $(OUT)/demo_random_columns.png
	$(BIN)/jaxtraj levels --world random_columns --levels position orientation angular_rate+control --methods psm --time-limit 120 --csv $(OUT)/demo_levels.csv --plot $(OUT)/demo_levels.png
	@echo "figures: $(OUT)/demo_random_columns.png $(OUT)/demo_levels.png"

# the quick tier (every module, one end-to-end plan per method; a few minutes) and everything
# (the slow end-to-end tests, the notebooks, the README's commands, the docs build, Dask): CI runs test-all
test: $(STAMP) lint
	$(BIN)/python -m pytest -q -m "not slow"

test-all: $(STAMP) lint
	$(BIN)/python -m pytest -q

# the solver tests again on the fast IPOPT backend (jaxtraj/ocp/_ipopt_c.py): the casadi wheel's
# libipopt goes into .fast/, not into the venv, so the venv's own backend stays cyipopt
FAST_LIB := $(CURDIR)/.fast/casadi/libipopt.so.3
test-fast: $(STAMP)
	test -e $(FAST_LIB) || $(BIN)/python -m pip install --quiet --no-deps --target .fast 'casadi>=3.6'
	JAXTRAJ_IPOPT=fast JAXTRAJ_IPOPT_LIBRARY=$(FAST_LIB) $(BIN)/python -m pytest -q -m "not slow" \
		tests/ocp/test_ipopt_backends.py tests/ocp/test_solver.py tests/test_reliability.py

# ruff (lint + format check) and basedpyright (pyright, its node runtime from a PyPI wheel)
lint: $(STAMP)
	$(BIN)/ruff check jaxtraj tests bench docs/griffe_comments.py
	$(BIN)/ruff format --check jaxtraj tests bench docs/griffe_comments.py
	$(BIN)/basedpyright

# the docs site (mkdocs-material + mkdocstrings) into site/; --strict: a broken reference fails
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --config-file docs/mkdocs.yml --site-dir $(CURDIR)/site

bench: $(STAMP)
	$(BIN)/python bench/bench_guess_levels.py --quick --out $(OUT)/bench

clean:
	rm -rf $(VENV) $(OUT) site .fast .pytest_cache
