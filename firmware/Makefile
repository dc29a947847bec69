# Native unit tests of the portable core, under ASan and UBSan (`make -C firmware test`).
# The PlatformIO builds of the boards live in pio.mk.
CC ?= gcc
PY ?= ../.venv/bin/python
BUILD := build/test
CFLAGS_COMMON := -std=c11 -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion -g -O1 \
	-Icore -Ihal -Itest
SAN := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
CORE_SRC := $(wildcard core/*.c) $(wildcard core/gen/*.c)
TEST_SRC := $(wildcard test/*.c)
HEADERS := $(wildcard core/*.h core/gen/*.h hal/*.h test/*.h)
VECTORS := $(wildcard ../protocol/vectors/*.json)

.PHONY: test clean

test: $(BUILD)/core_tests $(BUILD)/chain_walk.json
	cd $(BUILD)/../.. && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
		$(BUILD)/core_tests ../protocol/vectors $(BUILD)/chain_walk.json

$(BUILD)/core_tests: $(CORE_SRC) $(TEST_SRC) $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS_COMMON) $(SAN) -o $@ $(CORE_SRC) $(TEST_SRC) -lcjson

# The end-to-end walk the firmware must reproduce, computed by protocol/bipedq_core/chain.py.
$(BUILD)/chain_walk.json: test/chain_walk_vector.py ../protocol/bipedq_core/chain.py ../protocol/bipedq_core/profile.py \
		../protocol/bipedq_core/messages.py ../protocol/bipedq_core/table_layout.py ../host/bipedq/tablefile.py
	@mkdir -p $(BUILD)
	$(PY) test/chain_walk_vector.py > $@.tmp && mv $@.tmp $@

clean:
	rm -rf $(BUILD)
