# quadpilot top-level Makefile: `make demo` and `make test` set everything up from scratch.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Debian packages the C tests need: host clang (second compiler, libFuzzer), cross compilers
# for ARMv7/AArch64 (qemu-user), Cortex-M4F/M3 (qemu-system-arm with semihosting) and RV32IMC
# (riscv64-unknown-elf with picolibc headers, qemu-user).
APT_PACKAGES := build-essential clang gcc-arm-linux-gnueabihf gcc-aarch64-linux-gnu gcc-arm-none-eabi \
                libnewlib-arm-none-eabi qemu-user qemu-system-arm \
                gcc-riscv64-unknown-elf picolibc-riscv64-unknown-elf
APT_STAMP := $(VENV)/.apt-installed

.PHONY: setup system-deps demo test test-slow wheel-smoke core-install bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 'setuptools>=77' wheel
	$(PY) -m pip install --quiet -e '.[dev,train,report,ray,byop,tensorboard]'
	touch $(STAMP)

# Installs the Debian packages when missing (needs root and apt-get; otherwise says what to do).
$(APT_STAMP): | $(STAMP)
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian packages: $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else echo "note: missing Debian packages (their tests will skip): $$missing"; fi; \
	fi
	touch $(APT_STAMP)

setup: $(STAMP)
system-deps: $(APT_STAMP)

demo: setup
	$(VENV)/bin/quadpilot demo

test: setup system-deps
	$(PY) -m ruff check .
	$(PY) -m pytest -q
	$(MAKE) --no-print-directory wheel-smoke

# The wheel (not the editable install) in a fresh venv, `quadpilot demo` from an empty folder.
wheel-smoke: setup
	.ci/wheel_smoke.sh $(PY)

# The core (no extras, no torch) in a fresh venv from the package index: export c, sitl, eval DIR.
core-install: setup
	.ci/core_install.sh $(PY)

# The slow suite also drives the firmware from MAVProxy (its GUI dependencies are heavy, so it
# is an extra of its own, installed here only). Two workers (pytest-xdist), each taking whole
# test files: a file's tests share its module fixtures and build folders (c_runtime/build).
test-slow: setup system-deps
	$(PY) -m pip install --quiet -e '.[gcs]'
	$(PY) -m pytest -q -m slow -n 2 --dist loadfile

bench: setup
	$(PY) -m pip install --quiet -e '.[mcu]'
	$(PY) bench/sim_throughput.py
	$(PY) bench/time_to_hover.py
	$(PY) bench/random_starts.py
	$(PY) bench/cli_help.py

clean:
	rm -rf $(VENV) build runs c_runtime/build firmware_sim/build
