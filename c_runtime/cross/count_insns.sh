#!/bin/sh
# count_insns.sh POLICY_DIR BUILD_DIR [m4f|m3] - guest instructions per inference of a
# generated policy on the emulated Cortex-M4F (mps2-an386) or Cortex-M3 (mps2-an385), -Os.
# Method: qemu-system-arm -d in_asm,exec,nochain logs every translated block with its
# instructions (in_asm) and every execution of a block (exec; nochain makes qemu log each
# one instead of jumping block to block). Executed instructions = sum over executions of the
# block's length. The harness (m4/count_main.c) is run with 1 and with 11 inferences; a
# tenth of the difference is one inference, start-up and exit excluded.
set -eu
P=$1; B=$2; CPU=${3:-m4f}
RT=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$B"
case $CPU in
    m4f) ARCH="-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
         BOARD=mps2-an386; QCPU=cortex-m4 ;;
    m3) ARCH="-mcpu=cortex-m3 -mfloat-abi=soft"; BOARD=mps2-an385; QCPU=cortex-m3 ;;
    *) echo "count_insns.sh: unknown CPU $CPU (m4f or m3)" >&2; exit 2 ;;
esac
count() { # runs -> executed instructions
    elf="$B/count_$1.elf"; log="$B/count_$1.log"
    arm-none-eabi-gcc -std=c99 -Wall -Wextra -Werror -pedantic -ffp-contract=off $ARCH -mthumb \
        -Os -nostartfiles --specs=nano.specs -L"$RT/m4" -T mps2_an386.ld -DQP_COUNT_RUNS="$1" \
        -I"$RT/include" -I"$P" -I"$RT/m4" "$RT/m4/count_main.c" "$RT/m4/startup.c" \
        "$RT/m4/semihost.c" "$P/policy.c" "$RT"/src/*.c -o "$elf"
    rm -f "$log"
    timeout 600 qemu-system-arm -M "$BOARD" -cpu "$QCPU" -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -d in_asm,exec,nochain -D "$log" -kernel "$elf"
    python3 - "$log" <<'PY'
import re, sys
length, current, total = {}, None, 0
for line in open(sys.argv[1], errors="replace"):
    if line.startswith("IN:"):
        current = None
    elif (m := re.match(r"0x([0-9a-f]+):", line)):
        if current is None:
            current = int(m.group(1), 16)
            length[current] = 0
        length[current] += 1
    elif line.startswith("Trace") and (m := re.search(r"/([0-9a-f]+)/", line)):
        total += length[int(m.group(1), 16)]
print(total)
PY
}
one=$(count 1); eleven=$(count 11)
echo "instructions per inference on $CPU ($(basename "$P")): $(( (eleven - one) / 10 ))"
