# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO   := out/demo

.PHONY: demo test test-class docs clean data bench

# (Re)create the venv whenever pyproject.toml changes.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

# The main job: the paper-simulation recipe from the shipped logs to C headers, then the paper check.
demo: $(STAMP)
	$(VENV)/bin/apt-sim paper-check --data data --out $(DEMO)/paper-check
	$(VENV)/bin/apt-run recipes/paper-simulation.yaml --out $(DEMO)

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q -n auto --dist loadgroup --no-loadscope-reorder --durations=15 -m "not sweep"

# The checks over class plants on all of them (tests/conftest.py's CLASS_SEEDS; make test runs one) and every
# case of the realization and plant sweeps (make test runs their representative cases). CI (.ci/run) runs it
# after make test.
test-class: $(STAMP)
	APT_DESIGN_CLASS=full MPLBACKEND=Agg $(PY) -m pytest -q -n auto --dist loadgroup --durations=5 \
		-m "sweep or class_plants"

# The documentation site (docs/_build/html); warnings are errors. make test builds it too (tests/test_docs.py).
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

# Regenerate the shipped simulated logs (see data/README.md).
data: $(STAMP)
	sh data/regenerate.sh

clean:
	rm -rf $(VENV) out .pytest_cache docs/_build docs/api/generated docs/generated

# Run every benchmark and rewrite BENCHMARKS.md with their output (minutes, not part of make test).
bench: $(STAMP)
	sh benchmarks/run_all.sh
