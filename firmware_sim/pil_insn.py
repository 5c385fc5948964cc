"""Instructions executed per control step by the PIL image, counted from qemu's own logs.

Debian's qemu 7.2 ships no TCG plugins (no libinsn.so), and its `-icount` only paces the
virtual clock, so the count comes from two log streams qemu always has:
  - `in_asm`: the guest instructions of each translation block (TB), once per translation;
  - `exec` with `nochain`: one line per TB executed (chaining off, so none is skipped).
Instructions executed = the sum, over executed TBs, of the instructions in that TB (keyed by
its start address, the latest translation). Interrupts are taken between TBs, so the count is
exact for this image (it takes no exception inside a block).

The firmware sleeps in WFI between interrupts, so the trace splits into wakes, each ending
with the TB that holds the `wfi`. A wake that handled no received byte (a 1 kHz SysTick with
nothing to do) is idle time, not control work, and is left out. A control step is every
remaining wake after the one that ran the policy for the previous step, up to and including
the one that runs it for this step: receiving and parsing its ~310 bytes (UART interrupts,
each draining what has arrived), checking, building the observation, the policy, packing and
sending the answer. The first step (boot) is left out. A 1 Hz heartbeat or counters burst that
falls into a step's wakes is part of that step (it is what the board would pay then): it shows
in the maximum.
"""

from __future__ import annotations

import re

import numpy as np

QEMU_LOG_FLAGS = ["-d", "in_asm,exec,nochain"]
STEP_SYMBOL = "quadpilot_policy"  # runs once per accepted state
WORK_SYMBOLS = ("qp_uart0_rx_handler", "fw_stream_take")  # a wake that received bytes
_TRACE = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/[0-9a-f]+/[0-9a-f]+\] ?(\S*)")
_INSN = re.compile(r"^0x([0-9a-f]+):\s")
METHOD = ("qemu 7.2 -d in_asm,exec,nochain: instructions per executed translation block, "
          "summed over the wakes (WFI to WFI) that handled received bytes, from one policy "
          "call to the next; idle SysTick wakes and the boot step left out")


def step_instructions(log_lines) -> list[int]:
    """Instructions of each control step in a qemu log (see the module doc)."""
    tb_size: dict[int, int] = {}
    tb_wfi: dict[int, bool] = {}
    steps: list[int] = []
    tb_start, tb_n, tb_has_wfi = None, 0, False
    step = wake = 0
    wake_work = wake_step = False
    seen_step = False

    def end_translation():
        if tb_start is not None:
            tb_size[tb_start] = tb_n
            tb_wfi[tb_start] = tb_has_wfi

    for line in log_lines:
        if line.startswith("Trace "):
            m = _TRACE.match(line)
            if not m:
                continue
            pc, sym = int(m.group(1), 16), m.group(2)
            wake += tb_size.get(pc, 0)
            wake_work |= sym in WORK_SYMBOLS
            wake_step |= sym == STEP_SYMBOL
            if tb_wfi.get(pc, False):  # the wake ends here
                if wake_work:
                    step += wake
                if wake_step:
                    if seen_step:
                        steps.append(step)
                    seen_step = True
                    step = 0
                wake, wake_work, wake_step = 0, False, False
        elif line.startswith("IN:"):
            end_translation()
            tb_start, tb_n, tb_has_wfi = None, 0, False
        else:
            m = _INSN.match(line)
            if m:
                if tb_start is None:
                    tb_start = int(m.group(1), 16)
                tb_n += 1
                tb_has_wfi |= "wfi" in line.split(":", 1)[1].split()
            elif not line.strip():
                end_translation()
                tb_start = None
    return steps


def summary(steps: list[int]) -> dict:
    a = np.array(steps, dtype=np.int64)
    return {"median": int(np.median(a)) if len(a) else None,
            "max": int(a.max()) if len(a) else None,
            "min": int(a.min()) if len(a) else None,
            "steps_counted": int(len(a)), "method": METHOD}
