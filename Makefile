# duffing-lattice: every target creates .venv when missing and installs the package into it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= results

.PHONY: demo test lint bench check-derivation clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,dask]'
	$(VENV)/bin/duffing-lattice compile
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/duffing-lattice reproduce --quick --out $(OUT)

test: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples
	$(VENV)/bin/mypy
	$(PY) -m pytest -q -n 2

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

check-derivation: $(STAMP)
	DUFFING_SLOW_DERIVATION=1 $(PY) -m pytest -q tests/test_derive.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
