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

# Accuracy on captures from Mitsuba 3, a physically based renderer (tests/bench/bench_mitsuba.py):
# installs Mitsuba (the pyproject extra) and an LLVM new enough for its fast CPU variant
# (without it Mitsuba runs its slower scalar variant). ARGS pass on, e.g. ARGS=--quick.
MITSUBA_APT := libllvm19
.PHONY: bench-mitsuba
bench-mitsuba: venv
	@dpkg-query -W -f='$${Status}\n' $(MITSUBA_APT) 2>/dev/null | grep -q 'install ok installed' || \
	  (export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && \
	   apt-get install -y -qq --no-install-recommends $(MITSUBA_APT) >/dev/null) || \
	  echo "bench-mitsuba: $(MITSUBA_APT) not installed: Mitsuba runs its scalar variant"
	@$(PY) -c 'import mitsuba' 2>/dev/null || $(PY) -m pip install -q -e 'daemon[mitsuba]'
	cd $(ROOT) && $(PY) -m tests.bench.bench_mitsuba $(ARGS)
