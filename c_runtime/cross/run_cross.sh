#!/bin/sh
# run_cross.sh DIR - build the bit-exactness harness of every policy in DIR (prepared by
# `python -m quadpilot.export.crosscheck prepare DIR`) for each target, run it on DIR/inputs.bin
# and compare with the numpy reference's DIR/SHAPE/expected.bin byte for byte. A policy folder
# with its own inputs.bin (another input width) reads that instead of DIR/inputs.bin.
# A target whose compiler or emulator is missing is reported as SKIP; any mismatch fails.
set -u
DIR=$1
RT=$(cd "$(dirname "$0")/.." && pwd)
WARN="-std=c99 -Wall -Wextra -Werror -pedantic -ffp-contract=off"
M4="-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -Os"
fail=0

have() { command -v "$1" >/dev/null 2>&1; }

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
    if ! have "$cc" || { [ -n "$emu" ] && ! have "${emu%% *}"; }; then
        echo "SKIP $name: $cc${emu:+ or $emu} not installed"; return
    fi
    for p in "$DIR"/*/; do
        p=${p%/}; exe="$p/harness_$name"
        if ! "$cc" $WARN "$@" -I"$RT/include" -I"$p" -I"$RT/cross" "$RT/cross/qp_harness_host.c" \
                "$p/policy.c" "$RT"/src/*.c -o "$exe"; then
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
else echo "SKIP gcc-m32-sse2: gcc-multilib not installed (it conflicts with the cross compilers)"
fi

if have arm-none-eabi-gcc && have qemu-system-arm; then
    for p in "$DIR"/*/; do
        p=${p%/}; elf="$p/harness_m4.elf"; out="$p/out_m4.bin"; rm -f "$out"
        if ! arm-none-eabi-gcc $WARN $M4 -nostartfiles --specs=nano.specs -T "$RT/m4/mps2_an386.ld" \
                -DQP_INPUT_PATH="\"$(inputs "$p")\"" -DQP_OUTPUT_PATH="\"$out\"" \
                -I"$RT/include" -I"$p" -I"$RT/cross" -I"$RT/m4" "$RT/m4/qp_harness_m4.c" \
                "$RT/m4/startup.c" "$RT/m4/semihost.c" "$p/policy.c" "$RT"/src/*.c -o "$elf"; then
            echo "FAIL cortex-m4f: build"; fail=1; continue
        fi
        timeout 600 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none \
            -serial none -semihosting-config enable=on,target=native -kernel "$elf" \
            || { echo "FAIL cortex-m4f $(basename "$p"): run"; fail=1; continue; }
        check cortex-m4f "$p" "$out"
    done
else
    echo "SKIP cortex-m4f: arm-none-eabi-gcc or qemu-system-arm not installed"
fi
exit $fail
