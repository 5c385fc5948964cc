#!/bin/sh
# run_cross.sh DIR - build the bit-exactness harness of every policy in DIR (prepared by
# `python -m quadpilot.export.crosscheck prepare DIR`) for each target, run it on DIR/inputs.bin
# and compare with the numpy reference's DIR/SHAPE/expected.bin byte for byte. A policy folder
# with its own inputs.bin (another input width) reads that instead of DIR/inputs.bin.
# A target whose compiler or emulator is missing is reported as SKIP; any mismatch fails.
# QP_CROSS_BUILDS="gcc-O2 cortex-m4f ..." runs only the builds named (default: every one).
# QP_CROSS_TIMEOUT_S: seconds one emulated run may take (default 1200; a soft-float Cortex-M3
# on 100,000 rows of the 256-128 model needs more).
# Each build compiles the runtime once (DIR/runtime_NAME/*.o, the same flags), then links it
# with each policy's own objects.
set -u
DIR=$1
RT=$(cd "$(dirname "$0")/.." && pwd)
WARN="-std=c99 -Wall -Wextra -Werror -pedantic -ffp-contract=off"
M4="-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os"
M3="-mcpu=cortex-m3 -mfloat-abi=soft -mthumb -Os"
M33="-mcpu=cortex-m33 -mfpu=fpv5-sp-d16 -mfloat-abi=hard -mthumb -Os"
RV32="-march=rv32imc -mabi=ilp32 -Os"
fail=0

have() { command -v "$1" >/dev/null 2>&1; }

selected() { # name -> whether QP_CROSS_BUILDS (if set) names this build
    case " ${QP_CROSS_BUILDS:-$1} " in *" $1 "*) return 0 ;; esac
    return 1
}

runtime() { # name cc flags... -> compiles c_runtime/src once for this build, prints the objects
    obj="$DIR/runtime_$1"; cc=$2; shift 2
    rm -rf "$obj" && mkdir -p "$obj" || return 1
    (cd "$obj" && "$cc" $WARN "$@" -I"$RT/include" -c "$RT"/src/*.c) || return 1
    echo "$obj"/*.o
}

inputs() { # shape-dir -> its input file
    if [ -f "$1/inputs.bin" ]; then echo "$1/inputs.bin"; else echo "$DIR/inputs.bin"; fi
}

check() { # name shape-dir output
    if cmp -s "$2/expected.bin" "$3"; then
        act=$(sed -n 's/^#define QP_ACT_DIM \([0-9]*\).*/\1/p' "$2/policy.h")
        rows=$(( $(wc -c < "$3") / (4 + 4 * act) ))
        echo "PASS $1 $(basename "$2"): $rows rows bit-exact"
    else
        echo "FAIL $1 $(basename "$2"): output differs from the reference ($(cmp -l "$2/expected.bin" "$3" 2>/dev/null | wc -l) bytes)"
        fail=1
    fi
}

host() { # name cc qemu flags...
    name=$1; cc=$2; emu=$3; shift 3
    selected "$name" || return 0
    if ! have "$cc" || { [ -n "$emu" ] && ! have "${emu%% *}"; }; then
        echo "SKIP $name: $cc${emu:+ or $emu} not installed"; return
    fi
    objs=$(runtime "$name" "$cc" "$@") || { echo "FAIL $name: build"; fail=1; return; }
    for p in "$DIR"/*/; do
        p=${p%/}; exe="$p/harness_$name"
        [ -f "$p/policy.c" ] || continue
        if ! "$cc" $WARN "$@" -I"$RT/include" -I"$p" -I"$RT/cross" "$RT/cross/qp_harness_host.c" \
                "$p/policy.c" $objs -o "$exe"; then
            echo "FAIL $name: build"; fail=1; continue
        fi
        $emu "$exe" "$(inputs "$p")" "$p/out_$name.bin" || { echo "FAIL $name: run"; fail=1; continue; }
        check "$name" "$p" "$p/out_$name.bin"
    done
}

host gcc-O0 gcc "" -O0
host gcc-O2 gcc "" -O2
host gcc-O3 gcc "" -O3
host gcc-O3-avx2 gcc "" -O3 -mavx2
host clang-O2 clang "" -O2
host armv7hf-O2 arm-linux-gnueabihf-gcc "qemu-arm -L /usr/arm-linux-gnueabihf" -O2 -static
host aarch64-O3 aarch64-linux-gnu-gcc "qemu-aarch64 -L /usr/aarch64-linux-gnu" -O3 -static
if gcc -m32 -msse2 -mfpmath=sse -x c -o /dev/null - <<'C' 2>/dev/null
int main(void) { return 0; }
C
then host gcc-m32-sse2 gcc "" -O2 -m32 -msse2 -mfpmath=sse
elif selected gcc-m32-sse2; then
    echo "SKIP gcc-m32-sse2: gcc-multilib not installed (it conflicts with the cross compilers)"
fi

mps2() { # name board cpu linker-script flags... (bare-metal Cortex-M on qemu-system-arm)
    name=$1; board=$2; cpu=$3; ld=$4; shift 4
    selected "$name" || return 0
    if ! have arm-none-eabi-gcc || ! have qemu-system-arm; then
        echo "SKIP $name: arm-none-eabi-gcc or qemu-system-arm not installed"; return
    fi
    objs=$(runtime "$name" arm-none-eabi-gcc "$@" --specs=nano.specs) \
        || { echo "FAIL $name: build"; fail=1; return; }
    for p in "$DIR"/*/; do
        p=${p%/}; elf="$p/harness_$name.elf"; out="$p/out_$name.bin"; rm -f "$out"
        [ -f "$p/policy.c" ] || continue
        if ! arm-none-eabi-gcc $WARN "$@" -nostartfiles --specs=nano.specs -L"$RT/m4" -T "$ld" \
                -DQP_INPUT_PATH="\"$(inputs "$p")\"" -DQP_OUTPUT_PATH="\"$out\"" \
                -I"$RT/include" -I"$p" -I"$RT/cross" -I"$RT/m4" "$RT/m4/qp_harness_m4.c" \
                "$RT/m4/startup.c" "$RT/m4/semihost.c" "$p/policy.c" $objs -o "$elf"; then
            echo "FAIL $name: build"; fail=1; continue
        fi
        timeout "${QP_CROSS_TIMEOUT_S:-1200}" qemu-system-arm -M "$board" -cpu "$cpu" -nographic -monitor none \
            -serial none -semihosting-config enable=on,target=native -kernel "$elf" \
            || { echo "FAIL $name $(basename "$p"): run"; fail=1; continue; }
        check "$name" "$p" "$out"
    done
}

mps2 cortex-m4f mps2-an386 cortex-m4 mps2_an386.ld $M4
mps2 cortex-m4f-O2 mps2-an386 cortex-m4 mps2_an386.ld $M4 -O2 # the speed build (README)
mps2 cortex-m3 mps2-an385 cortex-m3 mps2_an385.ld $M3
mps2 cortex-m33 mps2-an505 cortex-m33 mps2_an505.ld $M33 # Armv8-M: the DSP packed layout too

# RV32IMC (soft float from libgcc) as a static Linux program under qemu-riscv32: picolibc's
# headers and memcpy, its memory layout made large enough, our own start-up and syscalls.
if ! selected rv32imc; then
    :
elif have riscv64-unknown-elf-gcc && have qemu-riscv32; then
    objs=$(runtime rv32imc riscv64-unknown-elf-gcc $RV32 --specs=picolibc.specs) || objs=""
    [ -n "$objs" ] || { echo "FAIL rv32imc: build"; fail=1; }
    for p in "$DIR"/*/; do
        p=${p%/}; exe="$p/harness_rv32imc"; out="$p/out_rv32imc.bin"; rm -f "$out"
        [ -n "$objs" ] && [ -f "$p/policy.c" ] || continue
        if ! riscv64-unknown-elf-gcc $WARN $RV32 --specs=picolibc.specs -static -nostartfiles \
                -Wl,--defsym=__flash_size=0x400000,--defsym=__ram_size=0x400000 \
                -DQP_INPUT_PATH="\"$(inputs "$p")\"" -DQP_OUTPUT_PATH="\"$out\"" \
                -I"$RT/include" -I"$p" -I"$RT/cross" -I"$RT/rv32" "$RT/rv32/qp_harness_rv32.c" \
                "$RT/rv32/start.c" "$p/policy.c" $objs -o "$exe"; then
            echo "FAIL rv32imc: build"; fail=1; continue
        fi
        qemu-riscv32 "$exe" || { echo "FAIL rv32imc $(basename "$p"): run"; fail=1; continue; }
        check rv32imc "$p" "$out"
    done
else
    echo "SKIP rv32imc: riscv64-unknown-elf-gcc or qemu-riscv32 not installed"
fi
exit $fail
