# The two commands of the README: `make demo` and `make test`. Both create .venv as needed.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# demo: the paper's reproduction on both plants (under a minute on 2 cores with warm kernels). Both targets first compile
# the laws into their cache (python -m aeroarm._jit: about 15 s after an install or a change, else 1 s).
demo: $(STAMP)
	$(PY) -m aeroarm._jit
	$(VENV)/bin/aeroarm reproduce --out runs/reproduce

test: $(STAMP)
	$(PY) -m aeroarm._jit
	$(PY) -m pytest -q -n 2

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) bench/bench_plant.py
	$(PY) bench/bench_engine.py
	$(PY) bench/bench_step_parts.py
	$(PY) bench/bench_batch_memory.py
	$(PY) bench/bench_controllers.py
	$(PY) bench/bench_reproduce.py
	$(PY) bench/bench_sweep.py --samples 10

clean:
	rm -rf $(VENV) runs .pytest_cache
