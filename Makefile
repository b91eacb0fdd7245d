# Set-up and entry points. Every target creates .venv when it is missing and installs the
# project into it, so a fresh clone needs nothing but Python >= 3.10 and access to PyPI.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow lint bench headers clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/curvetrack demo --scenario default

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_receptance.py
	$(BIN)/python benchmarks/bench_support_changes.py
	$(BIN)/python benchmarks/bench_moving.py
	$(BIN)/python benchmarks/bench_fmu.py
	$(BIN)/python benchmarks/bench_cosim.py
	$(BIN)/python benchmarks/bench_rolling.py
	$(BIN)/python benchmarks/bench_rolling_supports.py
	$(BIN)/python benchmarks/bench_step_changes.py
	$(BIN)/python benchmarks/bench_model_exchange.py
	$(BIN)/python benchmarks/bench_sweep.py

# The C headers of FMU value references, from the variable tables (tests/test_variables.py
# fails while a committed header differs from its table).
headers: $(STAMP)
	$(BIN)/python -m fmu_src.track_variables
	$(BIN)/python -m vehicle_demo.vehicle_variables

clean:
	rm -rf results .pytest_cache build *.egg-info
