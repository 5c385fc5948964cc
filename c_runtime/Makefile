# c_runtime: kernels and observation builder for generated quadpilot policies.
#   make            static library build/libqp_runtime.a and the host unit-test programs
#   make test       run the C unit tests (host)
#   make sanitize   run the C unit tests under ASan + UBSan
#   make cross      bit-exactness of generated policies (float, int8, int16x8) vs the numpy
#                   references: host gcc/clang builds, ARMv7 hard-float and AArch64 (qemu-user),
#                   Cortex-M4F, M3 and M33 (qemu-system-arm), RV32IMC (qemu-riscv32)
#   make size       Cortex-M4F footprint: text/data/bss and worst-case stack (-fstack-usage),
#                   of the float policy, and of the int8 policy on the M4F and the M3; and
#                   instructions per inference under qemu (cross/count_insns.sh; the int8
#                   policy also on the Cortex-M33 and RV32IMC)
# Nothing here installs anything: see README.md for the Debian packages.

BUILD    ?= build
PYTHON   ?= ../.venv/bin/python
CC       ?= gcc
WARN     := -std=c99 -Wall -Wextra -Werror -pedantic
# -ffp-contract=off everywhere: a fused multiply-add rounds once where the reference rounds twice.
FPFLAGS  := -ffp-contract=off
CFLAGS   ?= -O2
ALL_CFLAGS := $(WARN) $(FPFLAGS) $(CFLAGS) -Iinclude

SRCS     := $(wildcard src/*.c)
OBJS     := $(SRCS:src/%.c=$(BUILD)/obj/%.o)
TESTS    := $(patsubst tests/%.c,%,$(wildcard tests/test_*.c))
TEST_BIN := $(TESTS:%=$(BUILD)/tests/%)
SAN_BIN  := $(TESTS:%=$(BUILD)/san/%)
SANFLAGS := -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

M4_CC    ?= arm-none-eabi-gcc
M4_SIZE  ?= arm-none-eabi-size
M4_FLAGS := -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os \
            -ffunction-sections -fdata-sections
CROSS_DIR := $(BUILD)/cross
CROSS_ROWS ?= 100000
SIZE_DIR := $(BUILD)/size

.PHONY: all test sanitize cross size contract clean

all: $(BUILD)/libqp_runtime.a $(TEST_BIN)

$(BUILD)/obj/%.o: src/%.c $(wildcard include/*.h src/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -c $< -o $@

$(BUILD)/libqp_runtime.a: $(OBJS)
	rm -f $@
	ar rcs $@ $^

$(BUILD)/tests/%: tests/%.c $(BUILD)/libqp_runtime.a tests/qp_test.h
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -Itests $< $(BUILD)/libqp_runtime.a -lm -o $@

$(BUILD)/san/%: tests/%.c $(SRCS) tests/qp_test.h
	@mkdir -p $(dir $@)
	$(CC) $(WARN) $(FPFLAGS) $(SANFLAGS) -Iinclude -Itests $< $(SRCS) -lm -o $@

test: $(TEST_BIN)
	@set -e; for t in $(TEST_BIN); do ./$$t; done

sanitize: $(SAN_BIN)
	@set -e; for t in $(SAN_BIN); do ./$$t; done

# The Python side writes the policies, inputs and expected outputs; cross/run_cross.sh builds
# every target, runs it and compares the output files byte for byte (cmp).
cross:
	$(PYTHON) -m quadpilot.export.crosscheck prepare $(CROSS_DIR) --rows $(CROSS_ROWS)
	sh cross/run_cross.sh $(CROSS_DIR)

# Footprint of the 18-64-64-4 actor (regenerated each time, so it follows the generator).
size:
	$(PYTHON) -m quadpilot.export.crosscheck prepare $(SIZE_DIR) --rows 1000 --shapes tanh_64x64
	sh cross/m4_size.sh $(SIZE_DIR)/tanh_64x64 $(BUILD)/m4size
	sh cross/m4_size.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/m4size_int8 m4f
	sh cross/m4_size.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/m3size_int8 m3
	sh cross/count_insns.sh $(SIZE_DIR)/tanh_64x64 $(BUILD)/insns m4f
	sh cross/count_insns.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/insns_int8 m4f
	sh cross/count_insns.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/insns_int8_m3 m3
	sh cross/count_insns.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/insns_int8_m33 m33
	sh cross/count_insns.sh $(SIZE_DIR)/tanh_64x64_int8 $(BUILD)/insns_int8_rv32 rv32

# include/qp_contract.h is generated from sim/contract.py (committed, so C builds need no
# Python; a test fails while it is stale): regenerate it after changing the contract.
contract:
	$(PYTHON) -m quadpilot.sim.contract_header include/qp_contract.h

clean:
	rm -rf $(BUILD)
