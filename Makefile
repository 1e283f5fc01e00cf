# make demo: create .venv, install, run a docking episode.  make test: same, then the tests.
# make bench: create .venv, install, run every benchmark in benchmarks/ (they print timings;
# peers.py needs the 'peers' extra, pip install -e '.[peers]', and prints one line without it).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mppidock run --scenario front --seed 0 --out runs/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/lidar.py
	$(BIN)/python benchmarks/mppi_step.py
	$(BIN)/python benchmarks/perception_accuracy.py
	$(BIN)/python benchmarks/closed_loop.py
	$(BIN)/python benchmarks/env_step.py
	$(BIN)/python benchmarks/peers.py

clean:
	rm -rf $(VENV) runs build src/*.egg-info
