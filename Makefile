# Fresh machine: `make demo` or `make test` creates .venv and installs from this repo's own files.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench results clean venv

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	$(BIN)/python -m sitl.kernels  # compile the numba kernels once, before any SITL starts
	touch $(STAMP)

venv: $(STAMP)

DEMO_MISSION := missions/asv2_quad2_lawnmower_modified.toml
DEMO_OUT := runs/asv2_quad2_lawnmower_modified

demo: $(STAMP)
	$(BIN)/python -m bench.demo
	$(BIN)/groundstation run $(DEMO_MISSION) --lockstep --out $(DEMO_OUT)
	$(BIN)/groundstation report $(DEMO_OUT)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python -m bench.steps_per_second
	$(BIN)/python -m bench.bus_latency
	$(BIN)/python -m bench.recorder_overhead

# Regenerates docs/results.md (report tables beside ours) and docs/loss-study.md (+ figure).
results: $(STAMP)
	$(BIN)/python -m bench.reproduce
	$(BIN)/python -m bench.loss_study

clean:
	rm -rf $(VENV) build *.egg-info
