# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO   := out/demo

.PHONY: demo test clean data bench

# (Re)create the venv whenever pyproject.toml changes.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job until the recipe engine lands: logs -> models -> controllers -> C headers, then the report.
BIN := $(VENV)/bin
demo: $(STAMP)
	mkdir -p $(DEMO)
	$(BIN)/apt-identify fsm data/fsm_chirp_small.npz data/fsm_multisine_small.npz \
		data/fsm_sine_1hz_50V.npz data/fsm_sine_10hz_50V.npz -o $(DEMO)/fsm.json
	$(BIN)/apt-sim predict $(DEMO)/fsm.json data/fsm_triangle_2hz_30V_holdout.npz -o $(DEMO)/predict_triangle.npz
	$(BIN)/apt-identify inverse $(DEMO)/fsm.json data/fsm_sine_1hz_50V.npz data/fsm_sine_10hz_50V.npz \
		data/fsm_amsine_2hz_50V.npz -o $(DEMO)/inverse.json
	$(BIN)/apt-synth pi $(DEMO)/fsm.json --phase-margin 60 --crossover-hz 80 -o $(DEMO)/pi.json
	$(BIN)/apt-export $(DEMO)/pi.json --fs 10000 --name fsm_pi --model $(DEMO)/fsm.json -o $(DEMO)/fsm_pi.h
	$(BIN)/apt-export $(DEMO)/inverse.json --fs 10000 --name fsm_ff --precision float -o $(DEMO)/fsm_ff.h
	$(BIN)/apt-identify gimbal data/gimbal_*.npz -o $(DEMO)/gimbal.json
	$(BIN)/apt-synth cascade $(DEMO)/gimbal.json -o $(DEMO)/cascade.json
	$(BIN)/apt-export $(DEMO)/cascade.json --fs 10000 --name gimbal -o $(DEMO)/gimbal.h
	$(BIN)/apt-sim paper-check --data data --out $(DEMO)

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q

# Regenerate the shipped simulated logs (see data/README.md).
data: $(STAMP)
	sh data/regenerate.sh

clean:
	rm -rf $(VENV) out .pytest_cache

# Run every benchmark and rewrite BENCHMARKS.md with their output (minutes, not part of make test).
bench: $(STAMP)
	sh benchmarks/run_all.sh
