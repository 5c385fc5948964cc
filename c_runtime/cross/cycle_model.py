"""Estimated Cortex-M4 cycles of an executed qemu trace (`-d in_asm,exec,nochain`).

python3 cycle_model.py LOG [LOG_MORE RUNS_MORE_MINUS_ONE] prints one JSON object: executed
instructions and estimated cycles (per instruction class), of LOG, or per inference as
(LOG_MORE - LOG) / RUNS when two logs of 1 and 1 + RUNS inferences are given.

The table is the Cortex-M4 Technical Reference Manual's (ARM DDI 0439B, 3.3.1 "Cortex-M4
instruction set summary") and the FPU's (7.2.3 "FPU instruction set table"), with the
ranges taken at these points: P (pipeline refill after a taken branch) = 1, so a taken
branch is 2 cycles; a load or store 2 (a run of neighbouring loads pipelines to N + 1: not
modelled, so loads are slightly over-counted); LDM/STM/PUSH/POP/VLDM/VSTM 1 + N (+ P if
they load PC); SDIV/UDIV 7 (2..12, data dependent); VMLA/VMLS/VFMA 3; VDIV/VSQRT 14; IT 1
(it folds into the next instruction sometimes: over-counted); everything else 1. No wait
states (the MPS2 boards run code from zero-wait SRAM; an STM32F4 at 168 MHz has 5 flash
wait states hidden by its ART accelerator, so its real figure is somewhat higher). The
branch taken or not is read from the trace: the next block executed is not the fall-through.
Stdlib only, so the cross scripts can run it with any python3.
"""

from __future__ import annotations

import json
import re
import sys
from collections import Counter

INSN = re.compile(r"0x([0-9a-f]+):\s+([0-9a-f]{4})(?: ([0-9a-f]{4}))?\s+(\S+)\s*(.*)")
TRACE = re.compile(r"/([0-9a-f]+)/")
CONDS = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
         "gt", "le", "al")
MHZ = 168.0
LOADS_STORES = ("ldr", "str", "vldr", "vstr")


def base(mnem: str) -> str:
    """The mnemonic without .w/.f32 suffixes and condition codes (beq -> b, movlo -> mov)."""
    m = mnem.split(".")[0]
    for c in CONDS:
        if m.endswith(c) and len(m) > len(c) and m[:-len(c)] in (
                "b", "mov", "add", "sub", "rsb", "lsl", "lsr", "orr", "and", "ldr", "str", "cmp"):
            return m[:-len(c)]
    return m


def n_regs(operands: str) -> int:
    """Registers in a {...} list: {r4, r5, lr} -> 3, {s16-s23} -> 8."""
    inner = operands[operands.find("{") + 1:operands.find("}")]
    total = 0
    for part in inner.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = (int(p.strip()[1:]) for p in part.split("-"))
            total += hi - lo + 1
        elif part:
            total += 1
    return total


def classify(mnem: str, operands: str, taken: bool) -> tuple[str, int]:
    """(class, cycles) of one executed instruction on the Cortex-M4."""
    m = base(mnem)
    if m in ("b", "bl", "bx", "blx", "cbz", "cbnz"):
        return "branch", 2 if taken or m in ("bl", "blx", "bx") else 1
    if m in ("push", "stm", "stmia", "stmdb", "vpush", "vstm", "vstmia", "vstmdb"):
        return "load/store multiple", 1 + n_regs(operands)
    if m in ("pop", "ldm", "ldmia", "ldmdb", "vpop", "vldm", "vldmia", "vldmdb"):
        return "load/store multiple", 1 + n_regs(operands) + (1 if "pc" in operands else 0)
    if m in ("ldrd", "strd"):
        return "load/store", 3
    if m.startswith(LOADS_STORES):
        return "load/store", 2
    if m in ("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"):
        return "FPU multiply-accumulate", 3
    if m in ("vdiv", "vsqrt"):
        return "FPU divide/sqrt", 14
    if m.startswith("v"):
        return "FPU other", 1
    if m in ("sdiv", "udiv"):
        return "integer divide", 7
    if m in ("mul", "muls", "mla", "mls", "smull", "umull", "smlal", "umlal", "smlad", "smladx",
             "smlsd", "smuad", "smlabb", "smulbb", "smmul", "smmla"):
        return "integer multiply(-accumulate)", 1
    if m.startswith("it"):
        return "IT", 1
    return "ALU", 1


def parse(path: str):
    """Counter of (class -> instructions), Counter of (class -> cycles)."""
    blocks: dict[int, list] = {}
    current = None
    order: list[int] = []
    for line in open(path, errors="replace"):
        if line.startswith("IN:"):
            current = None
        elif (m := INSN.match(line)):
            addr = int(m.group(1), 16)
            if current is None:
                current = addr
                blocks[current] = []
            size = 4 if m.group(3) else 2
            blocks[current].append((addr, size, m.group(4), m.group(5)))
        elif line.startswith("Trace") and (m := TRACE.search(line)):
            order.append(int(m.group(1), 16))
    insns, cycles = Counter(), Counter()
    for i, start in enumerate(order):
        body = blocks[start]
        nxt = order[i + 1] if i + 1 < len(order) else None
        last_addr, last_size = body[-1][0], body[-1][1]
        for addr, size, mnem, ops in body:
            taken = addr == last_addr and nxt is not None and nxt != last_addr + last_size
            cls, cyc = classify(mnem, ops, taken)
            insns[cls] += 1
            cycles[cls] += cyc
    return insns, cycles


def main(argv: list[str]) -> int:
    insns, cycles = parse(argv[1])
    runs = 1
    if len(argv) == 4:
        more_i, more_c = parse(argv[2])
        runs = int(argv[3])
        insns = Counter({k: more_i[k] - insns[k] for k in more_i})
        cycles = Counter({k: more_c[k] - cycles[k] for k in more_c})
    total_c = sum(cycles.values()) / runs
    print(json.dumps({
        "instructions": round(sum(insns.values()) / runs),
        "cycles_m4": round(total_c),
        "us_at_168mhz": round(total_c / MHZ, 1),
        "by_class": {k: {"instructions": round(insns[k] / runs), "cycles": round(cycles[k] / runs)}
                     for k in sorted(insns, key=lambda k: -cycles[k])},
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
