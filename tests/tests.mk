# Python test and benchmark rules (included from the top-level Makefile).
PYTEST_ARGS ?=
.PHONY: test-python bench-python
test-python: venv firmware-posix
	cd $(ROOT) && $(VENV)/bin/ruff check --config daemon/pyproject.toml --quiet daemon tests
	cd $(ROOT) && $(PY) -m pytest -c daemon/pyproject.toml --rootdir=$(ROOT) -q tests $(PYTEST_ARGS)

bench-python: venv
	cd $(ROOT) && $(PY) -m tests.bench

# The soak: 10,000 simulated parts with random faults (tests/bench/bench_soak.py).
.PHONY: soak
soak: venv firmware-posix
	cd $(ROOT) && $(PY) -m tests.bench soak
