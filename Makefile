# bipedq: the two commands a newcomer types are `make demo` and `make test`.
# Both run `make setup` first, which installs what this machine lacks.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export PLATFORMIO_DISABLE_UPGRADE_CHECK := true
export PLATFORMIO_SETTING_ENABLE_TELEMETRY := No
export PLATFORMIO_CORE_DIR := $(CURDIR)/firmware/.pio-core
FUZZ_SECONDS ?= 300

.PHONY: setup gen gen-check firmware test test-c test-fuzz-smoke test-pio test-py demo bench fuzz clean

setup:
	@bash scripts/setup.sh

gen: setup
	$(PY) protocol/generate.py

gen-check:
	$(PY) protocol/generate.py --check

# The three firmware images (native, qemu_stm32vl, cm530) that bipedq hil, flash and demo use.
firmware: setup
	$(MAKE) -C firmware -f pio.mk build

# Everything CI runs: generated files fresh, C unit tests under sanitizers, the fuzz smoke,
# PlatformIO builds of the three boards (with sizes), then every Python test (protocol, host,
# sim2d, and the hardware-in-the-loop tests of the real firmware).
test: setup
	$(MAKE) gen-check
	$(MAKE) test-c
	$(MAKE) test-fuzz-smoke
	$(MAKE) test-pio
	$(MAKE) test-py

test-c:
	$(MAKE) -C protocol/tests/c test
	$(MAKE) -C firmware test

test-fuzz-smoke:
	$(MAKE) -C firmware/fuzz smoke

test-pio:
	$(MAKE) -C firmware -f pio.mk test

test-py:
	$(PY) -m pytest -q --durations=15

demo: setup
	$(VENV)/bin/bipedq demo --out out

bench: setup
	$(MAKE) -C firmware -f pio.mk build
	$(VENV)/bin/bipedq bench all

fuzz: setup
	$(MAKE) -C firmware/fuzz run FUZZ_SECONDS=$(FUZZ_SECONDS)

clean:
	rm -rf out firmware/.pio firmware/build firmware/fuzz/build protocol/tests/c/build
