#!/bin/sh
# count_insns.sh POLICY_DIR BUILD_DIR [m4f|m3|m7] - guest instructions per inference of a
# generated policy on the emulated Cortex-M4F (mps2-an386), Cortex-M3 (mps2-an385) or Cortex-M7
# (mps2-an500), built with $OPT (default -Os; e.g. OPT=-O2). (Cortex-M33 on mps2-an505 needs
# its own memory map and start-up: our image locks up there.)
# Method: qemu-system-arm -d in_asm,exec,nochain logs every translated block with its
# instructions (in_asm) and every execution of a block (exec; nochain makes qemu log each
# one instead of jumping block to block). Executed instructions = sum over executions of the
# block's length. The harness (m4/count_main.c) is run with 1 and with 11 inferences; a
# tenth of the difference is one inference, start-up and exit excluded. cross/cycle_model.py
# turns the same trace into estimated Cortex-M4 cycles (its table; printed for every CPU, a
# Cortex-M4 figure only).
set -eu
P=$1; B=$2; CPU=${3:-m4f}
RT=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$B"
case $CPU in
    m4f) ARCH="-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
         BOARD=mps2-an386; QCPU=cortex-m4 ;;
    m3) ARCH="-mcpu=cortex-m3 -mfloat-abi=soft"; BOARD=mps2-an385; QCPU=cortex-m3 ;;
    m7) ARCH="-mcpu=cortex-m7 -mfpu=fpv5-sp-d16 -mfloat-abi=hard"
        BOARD=mps2-an500; QCPU=cortex-m7 ;;
    *) echo "count_insns.sh: unknown CPU $CPU (m4f, m3 or m7)" >&2; exit 2 ;;
esac
OPT=${OPT:--Os}
count() { # runs -> the trace of that many inferences, in $B/count_RUNS.log
    elf="$B/count_$1.elf"; log="$B/count_$1.log"
    arm-none-eabi-gcc -std=c99 -Wall -Wextra -Werror -pedantic -ffp-contract=off $ARCH -mthumb \
        $OPT -nostartfiles --specs=nano.specs -L"$RT/m4" -T mps2_an386.ld -DQP_COUNT_RUNS="$1" \
        -I"$RT/include" -I"$P" -I"$RT/m4" "$RT/m4/count_main.c" "$RT/m4/startup.c" \
        "$RT/m4/semihost.c" "$P/policy.c" "$RT"/src/*.c -o "$elf"
    rm -f "$log"
    timeout 600 qemu-system-arm -M "$BOARD" -cpu "$QCPU" -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -d in_asm,exec,nochain -D "$log" -kernel "$elf"
}
count 1; count 11
python3 "$RT/cross/cycle_model.py" "$B/count_1.log" "$B/count_11.log" 10 > "$B/cycles.json"
insns=$(sed 's/^{"instructions": \([0-9]*\).*/\1/' "$B/cycles.json")
echo "instructions per inference on $CPU ($(basename "$P")): $insns ($OPT)"
echo "estimated Cortex-M4 cycles: $(cat "$B/cycles.json")"
