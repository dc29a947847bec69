# PlatformIO builds of the three boards, offline (docs/firmware.md "Building offline").
#
#   make -C firmware -f pio.mk build   pio run: native, qemu_stm32vl, cm530
#   make -C firmware -f pio.mk size    flash and static RAM per board
#   make -C firmware -f pio.mk test    build + size report + the QEMU boot test
#   make -C firmware -f pio.mk clean
ROOT := $(abspath $(CURDIR)/..)
VENV_BIN := $(ROOT)/.venv/bin
PIO := $(VENV_BIN)/pio
PY := $(VENV_BIN)/python
ENVS := native qemu_stm32vl cm530

export PATH := $(VENV_BIN):$(PATH)
export PLATFORMIO_CORE_DIR ?= $(ROOT)/firmware/.pio-core
export PLATFORMIO_DISABLE_UPGRADE_CHECK := true
export PLATFORMIO_SETTING_ENABLE_TELEMETRY := No

.PHONY: build size test qemu-boot offline clean

# The local SCons package PlatformIO needs offline (idempotent, instant when present).
offline:
	@tools/pio_offline_setup.sh

# One build at a time: several people and test runs share this checkout's build folder.
build: offline
	@mkdir -p .pio
	flock .pio/build.lock $(PIO) run $(addprefix -e ,$(ENVS))

size: build
	$(PY) -m bipedq.experiments.benchmarks.firmware_size --sizes-only

qemu-boot: build
	cd $(ROOT) && $(PY) -m pytest -q hil_tests/test_qemu_boot.py

test: size qemu-boot

clean:
	rm -rf .pio/build
