# firmware_sim/Makefile - build, test and fuzz quadpilot_fw (the SITL flight-controller firmware).
#
#   make POLICY_DIR=DIR          build/quadpilot_fw         (DIR holds policy.c/policy.h from
#                                                            `quadpilot export c`)
#   make POLICY_DIR=DIR san      build/san/quadpilot_fw     (ASan + UBSan, aborts on any report)
#   make POLICY_DIR=DIR test     C unit tests, plain and under ASan + UBSan
#   make POLICY_DIR=DIR fuzz     libFuzzer on the MAVLink input path for FUZZ_SECONDS (clang)
#   make POLICY_DIR=DIR pil      build/pil/quadpilot_pil.elf: the bare-metal Cortex-M4F image
#                                for qemu-system-arm -M mps2-an386 (arm-none-eabi-gcc), with
#                                its link map (the footprint by part: pil_footprint.py)
#   make POLICY_DIR=DIR pil-fault-test   the same image with a test-only fault trigger
#
# MAVLink C code is generated here by pymavlink's mavgen from its bundled common.xml, into
# build/mavlink/, and included with -isystem: the generated headers are not C99-pedantic-clean
# (anonymous unions, enum values above INT_MAX) and are not ours to edit; our code is.
# Defaults for a checkout; quadpilot.firmware_sim.build passes all three (an installed copy
# has c_runtime/ as package data, and builds into the per-user cache).
ROOT := $(abspath ..)
PY ?= $(ROOT)/.venv/bin/python
RUNTIME ?= $(ROOT)/c_runtime
BUILD ?= build
POLICY_DIR ?= $(BUILD)/policy
FUZZ_SECONDS ?= 60
CC ?= cc
CLANG ?= clang

MAVLINK_DIR := $(BUILD)/mavlink
MAVLINK_STAMP := $(MAVLINK_DIR)/.stamp
COMMON_XML = $(shell $(PY) -c "import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), 'dialects', 'v20', 'common.xml'))")

FW_SRC := $(wildcard src/*.c)
FW_LIB_SRC := $(filter-out src/main.c,$(FW_SRC))
RT_SRC := $(wildcard $(RUNTIME)/src/*.c)
POLICY_SRC := $(POLICY_DIR)/policy.c
HDRS := $(wildcard src/*.h) $(wildcard $(RUNTIME)/include/*.h) $(POLICY_DIR)/policy.h \
        $(if $(CONTRACT_DIR),$(CONTRACT_DIR)/qp_contract.h)

WARN := -Wall -Wextra -Werror -pedantic
# -ffp-contract=off: no fused multiply-add, so C rounds exactly like the numpy reference.
# MAVLINK_ALIGNED_FIELDS=0: the generated getters copy bytes instead of casting pointers into
# the payload, so a frame may sit at any address (frames are packed structs, 291 bytes: every
# other one in an array is misaligned; Cortex-M4 faults on a misaligned ldrd/vldr).
# FW_VERSION: the project version as AUTOPILOT_VERSION.flight_sw_version, 0xMMmmpp00 (the
# low byte FIRMWARE_VERSION_TYPE_DEV).
FW_VERSION ?= $(shell $(PY) -c "import importlib.metadata as m; v = (m.version('quadpilot').split('.') + ['0'] * 3)[:3]; print('0x%02x%02x%02x00' % tuple(int(''.join(c for c in x if c.isdigit()) or 0) for x in v))")
# CONTRACT_DIR: a folder holding the qp_contract.h of another airframe (firmware_sim/build.py
# writes it); included first, its include guard then keeps c_runtime's (ardrone2's) out.
CFLAGS_BASE := -std=c99 -ffp-contract=off $(WARN) -Isrc \
               $(if $(CONTRACT_DIR),-include $(CONTRACT_DIR)/qp_contract.h) -I$(RUNTIME)/include \
               -I$(POLICY_DIR) -isystem $(MAVLINK_DIR) -DMAVLINK_ALIGNED_FIELDS=0 \
               -DFW_VERSION=$(FW_VERSION)
CFLAGS ?= -O2
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1
LDLIBS := -lm

.PHONY: all san test fuzz pil pil-fault-test clean
all: $(BUILD)/quadpilot_fw

ifeq ($(filter clean,$(MAKECMDGOALS)),)
ifneq ($(words $(wildcard $(POLICY_DIR)/policy.c $(POLICY_DIR)/policy.h)),2)
$(error no policy.c/policy.h in POLICY_DIR=$(POLICY_DIR): run 'quadpilot export all CKPT --out DIR' and pass POLICY_DIR=DIR)
endif
endif

$(MAVLINK_STAMP):
	@mkdir -p $(MAVLINK_DIR)
	$(PY) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 --output=$(MAVLINK_DIR) $(COMMON_XML)
	@touch $@

$(BUILD)/quadpilot_fw: $(FW_SRC) $(HDRS) $(POLICY_SRC) $(RT_SRC) $(MAVLINK_STAMP)
	$(CC) $(CFLAGS_BASE) $(CFLAGS) -o $@ $(FW_SRC) $(POLICY_SRC) $(RT_SRC) $(LDLIBS)

san: $(BUILD)/san/quadpilot_fw
$(BUILD)/san/quadpilot_fw: $(FW_SRC) $(HDRS) $(POLICY_SRC) $(RT_SRC) $(MAVLINK_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_BASE) $(SAN) -o $@ $(FW_SRC) $(POLICY_SRC) $(RT_SRC) $(LDLIBS)

TEST_SRC := tests_c/test_fw_link.c
$(BUILD)/test_fw_link: $(TEST_SRC) $(FW_LIB_SRC) $(HDRS) $(POLICY_SRC) $(RT_SRC) $(MAVLINK_STAMP)
	$(CC) $(CFLAGS_BASE) $(CFLAGS) -o $@ $(TEST_SRC) $(FW_LIB_SRC) $(POLICY_SRC) $(RT_SRC) $(LDLIBS)
$(BUILD)/san/test_fw_link: $(TEST_SRC) $(FW_LIB_SRC) $(HDRS) $(POLICY_SRC) $(RT_SRC) $(MAVLINK_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_BASE) $(SAN) -o $@ $(TEST_SRC) $(FW_LIB_SRC) $(POLICY_SRC) $(RT_SRC) $(LDLIBS)

test: $(BUILD)/test_fw_link $(BUILD)/san/test_fw_link $(BUILD)/san/quadpilot_fw
	$(BUILD)/test_fw_link
	$(BUILD)/san/test_fw_link

# libFuzzer: the harness feeds each input to fw_link_on_datagram (see fuzz/fuzz_datagram.c).
FUZZ_BIN := $(BUILD)/fuzz/fuzz_datagram
FUZZ_CORPUS := $(BUILD)/fuzz/corpus
$(FUZZ_BIN): fuzz/fuzz_datagram.c $(FW_LIB_SRC) $(HDRS) $(POLICY_SRC) $(RT_SRC) $(MAVLINK_STAMP)
	@mkdir -p $(dir $@)
	$(CLANG) $(CFLAGS_BASE) -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -o $@ fuzz/fuzz_datagram.c $(FW_LIB_SRC) $(POLICY_SRC) $(RT_SRC) $(LDLIBS)

fuzz: $(FUZZ_BIN)
	@mkdir -p $(FUZZ_CORPUS)
	$(PY) fuzz/make_seeds.py $(FUZZ_CORPUS)
	$(FUZZ_BIN) -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 -max_len=2048 \
	  -artifact_prefix=$(BUILD)/fuzz/ $(FUZZ_CORPUS)

# Bare-metal image: fw_core + fw_link + fw_stream (shared with the Linux build), the board code
# in pil/, the policy and c_runtime, c_runtime/m4's start-up and semihosting. -Os as in
# `make -C c_runtime size`. -nostdlib, libgcc only: no newlib (pil/pil_libc.c has the five
# string routines the image calls), so anything that needed libm, the heap or stdio would
# fail to link.
M4_CC ?= arm-none-eabi-gcc
M4_NM ?= arm-none-eabi-nm
M4_SIZE ?= arm-none-eabi-size
M4_OBJDUMP ?= arm-none-eabi-objdump
# Interrupt handlers run without FPU context saving (pil_board.c): they must hold no VFP code.
PIL_ISRS := qp_systick_handler qp_uart0_rx_handler
M4_DIR := $(RUNTIME)/m4
PIL_DIR := $(BUILD)/pil
PIL_ELF := $(PIL_DIR)/quadpilot_pil.elf
PIL_SRC := src/fw_core.c src/fw_link.c src/fw_stream.c src/fw_mavlink_crc.c src/fw_params.c \
           src/fw_services.c \
           $(wildcard pil/*.c) \
           $(M4_DIR)/startup.c $(M4_DIR)/semihost.c
# FW_ONE_LINK: the board has the simulator's link only; what only a GCS link needs is left out.
M4_FLAGS := -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os \
            -ffunction-sections -fdata-sections -fstack-usage -DFW_ONE_LINK
PIL_OBJ := $(addprefix $(PIL_DIR)/obj/,$(notdir $(PIL_SRC:.c=.o) $(POLICY_SRC:.c=.o) $(RT_SRC:.c=.o)))
vpath %.c src pil $(M4_DIR) $(POLICY_DIR) $(RUNTIME)/src
pil: $(PIL_ELF)
$(PIL_DIR)/obj/pil_libc.o: M4_FLAGS += -fno-tree-loop-distribute-patterns
# One object per source, so the link map attributes every byte of the image to its file.
$(PIL_DIR)/obj/%.o: %.c $(HDRS) $(wildcard pil/*.h) $(MAVLINK_STAMP)
	@mkdir -p $(dir $@)
	$(M4_CC) $(CFLAGS_BASE) $(M4_FLAGS) -Ipil -I$(M4_DIR) -c $< -o $@
# The link, and the checks on the linked image: $(1) the image, $(2) its objects.
define link_pil
	$(M4_CC) $(M4_FLAGS) -nostartfiles -nostdlib -Wl,--gc-sections \
	  -Wl,-Map=$(1:.elf=.map) -T pil/pil.ld $(2) -lgcc -o $(1).tmp
	@for f in $(PIL_ISRS); do if $(M4_OBJDUMP) -d --disassemble=$$$$f $(1).tmp | \
	  grep -qE '^ +[0-9a-f]+:.*\sv[a-z]+'; then echo "quadpilot_pil: $$$$f uses the FPU"; \
	  rm -f $(1).tmp; exit 1; fi; done
	mv $(1).tmp $(1)
	$(M4_SIZE) $(1)
endef
$(PIL_ELF): $(PIL_OBJ) pil/pil.ld
	$(call link_pil,$@,$(PIL_OBJ))

# The fault-test image: the same objects but pil_main.c built with PIL_TEST_FAULTS (see there).
PIL_FAULT_ELF := $(PIL_DIR)/quadpilot_pil_fault_test.elf
PIL_FAULT_OBJ := $(filter-out %/pil_main.o,$(PIL_OBJ)) $(PIL_DIR)/obj/pil_main_fault_test.o
pil-fault-test: $(PIL_FAULT_ELF)
$(PIL_DIR)/obj/pil_main_fault_test.o: pil/pil_main.c $(HDRS) $(wildcard pil/*.h) $(MAVLINK_STAMP)
	@mkdir -p $(dir $@)
	$(M4_CC) $(CFLAGS_BASE) $(M4_FLAGS) -DPIL_TEST_FAULTS -Ipil -I$(M4_DIR) -c $< -o $@
$(PIL_FAULT_ELF): $(PIL_FAULT_OBJ) pil/pil.ld
	$(call link_pil,$@,$(PIL_FAULT_OBJ))

clean:
	rm -rf $(BUILD)
