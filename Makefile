# packscan — top-level build.  `make run` and `make test` set everything up
# themselves (Debian packages, .venv) and are idempotent.  Each part of the
# tree keeps its own rules in a fragment included below, so the owners of
# firmware/, tests/ and deploy/ never edit the same file.
SHELL := /bin/bash
.DEFAULT_GOAL := help
ROOT := $(abspath .)
VENV := $(ROOT)/.venv
PY := $(VENV)/bin/python
STAMPS := $(ROOT)/.stamps

# Debian packages the project needs (installed with --no-install-recommends).
APT_PACKAGES := python3 python3-venv python3-dev build-essential cmake ninja-build \
	pkg-config libcmocka-dev gcc-arm-none-eabi libnewlib-arm-none-eabi \
	qemu-system-arm clang libclang-rt-14-dev libusb-1.0-0 libgl1 libgomp1 \
	mbpoll sqlite3 socat stm32flash openocd systemd \
	fonts-dejavu-core fonts-droid-fallback poppler-utils chromium chromium-driver

.PHONY: help setup apt venv run test test-python bench fuzz soak clean
help:
	@echo "make run    - set up and run the simulated line (config/sim.toml)"
	@echo "make test   - set up and run every test (firmware + daemon + system)"
	@echo "make bench  - benchmarks (figures printed, never asserted)"
	@echo "make fuzz   - longer fuzz runs"

setup: apt venv web-assets

# Installs only what is missing, so a second run costs a dpkg query.
apt: $(STAMPS)/apt
$(STAMPS)/apt: Makefile
	@missing=$$(for p in $(APT_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "apt: installing $$missing"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get update -qq && apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	fi
	@mkdir -p $(STAMPS) && touch $@

venv: $(VENV)/.installed
$(VENV)/.installed: daemon/pyproject.toml $(STAMPS)/apt
	@test -x $(PY) || python3 -m venv $(VENV)
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -m pip install -q -e 'daemon[test]'
	@touch $@

# The web interface's front-end packages (charts), from npm at the versions of the
# committed package-lock.json; node_modules/ is never committed.
WEB_ASSETS := daemon/packscan/web/assets
.PHONY: web-assets
web-assets: $(WEB_ASSETS)/node_modules/.installed
$(WEB_ASSETS)/node_modules/.installed: $(WEB_ASSETS)/package.json $(WEB_ASSETS)/package-lock.json
	@command -v npm >/dev/null || { echo "web-assets: npm not found (Node.js with npm installs the web interface's chart package)"; exit 1; }
	@cd $(WEB_ASSETS) && npm ci --omit=dev --no-audit --no-fund --omit-lockfile-registry-resolved --loglevel=error
	@touch $@

include firmware/firmware.mk
include tests/tests.mk

run: setup firmware-posix
	$(PY) -m packscan run --config config/sim.toml $(ARGS)

test: setup firmware-test test-python

bench: setup firmware-posix bench-python

fuzz: setup firmware-fuzz

clean:
	rm -rf $(STAMPS) firmware/build
