"""Processor-in-the-loop: a scenario flown by the bare-metal firmware image under qemu.

The image (`make -C firmware_sim pil`) runs on the emulated mps2-an386 board; the flight goes
through the same flight engine, controller (`FirmwareController`) and bit-exact check as
`quadpilot sitl`, over the board's UART instead of UDP (`pil_link.PilLink`). The report has the
SITL report's keys plus the image's footprint, its stack high-water mark (painted stack, read
from the firmware's 1 Hz NAMED_VALUE_INT "stack_hw" after the flight) and the instructions
per control step, counted in a second, short flight with qemu's exec log (`pil_insn`).
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

from quadpilot.firmware_sim.build import check_policy_airframe, pil_image
from quadpilot.firmware_sim.link import read_signing_key
from quadpilot.firmware_sim.pil_footprint import footprint
from quadpilot.firmware_sim.pil_insn import QEMU_LOG_FLAGS, step_instructions, summary
from quadpilot.firmware_sim.pil_link import LINKER_SCRIPT, PilLink, qemu_available
from quadpilot.firmware_sim.reference import MessageReference
from quadpilot.firmware_sim.scenario import fly_over_link, scenario_steps_task

STEP_TIMEOUT_S = 0.5  # an emulated board on a loaded host answers in ~10-50 ms
COUNT_STEPS = 20


def checked_flight(link: PilLink, fly):
    """Runs fly() on a started link; a HardFault reported by the image becomes the error."""
    try:
        return fly()
    except RuntimeError as exc:
        link.fw.stop()
        if link.fw.faulted:
            raise RuntimeError(f"the PIL image faulted: {fault_line(link)}") from exc
        raise


def fault_line(link: PilLink) -> str:
    return next((ln for ln in link.fw.stderr.splitlines() if "HARDFAULT" in ln),
                link.fw.stderr.strip()[-300:])


def count_instructions(image, reference: MessageReference, task, seed: int, steps: int,
                       sysid: int, failsafe_ms: int, key: bytes | None = None) -> dict:
    """instructions_per_step (median, max) over the first `steps` control steps of the flight,
    flown again with qemu's exec log on (about ten times slower, so kept short)."""
    task = replace(task, max_steps=min(task.max_steps, steps + 1))  # + the boot step
    with tempfile.TemporaryDirectory(prefix="quadpilot-pil-insn-") as tmp:
        log = Path(tmp) / "qemu.log"
        link = PilLink(image, sysid, failsafe_ms, key,
                       qemu_extra=[*QEMU_LOG_FLAGS, "-D", str(log)])
        with link:
            checked_flight(link, lambda: fly_over_link(
                link, reference, task, seed, step_timeout_s=5.0, max_resends=3, prove=False,
                through_termination=True))
        with open(log, errors="replace") as f:
            return summary(step_instructions(f))


def run_pil(policy_dir, scenario: str, speed: float = 0.2, seed: int = 0, *,
            steps: int | None = None, sysid: int = 1, failsafe_ms: int = 200,
            signing_key_file=None, step_timeout_s: float = STEP_TIMEOUT_S,
            max_resends: int = 20, count_steps: int = COUNT_STEPS, prove: bool = True,
            through_termination: bool = False, before_step=None, airframe=None) -> dict:
    """Fly `scenario` on the emulated board (the airframe simulated: None, ardrone2) and
    return the report."""
    reason = qemu_available()
    if reason:
        raise RuntimeError(f"PIL needs qemu-system-arm and arm-none-eabi-gcc: {reason}")
    if count_steps < 0:
        raise ValueError(f"--count-steps must be >= 0, got {count_steps}")
    check_policy_airframe(policy_dir, airframe)
    task = scenario_steps_task(scenario, speed, steps, airframe)
    reference = MessageReference(policy_dir)
    image = pil_image(policy_dir, airframe)
    key = read_signing_key(signing_key_file) if signing_key_file else None
    link = PilLink(image, sysid, failsafe_ms, key)
    with link:
        flown, trace = checked_flight(link, lambda: fly_over_link(
            link, reference, task, seed, before_step=before_step, step_timeout_s=step_timeout_s,
            max_resends=max_resends, prove=prove, through_termination=through_termination))
        board = link.board_report()
    if link.fw.faulted:
        raise RuntimeError(f"the PIL image faulted: {fault_line(link)}")
    report = {
        "scenario": scenario, "speed": speed, "seed": seed, "lockstep": True,
        "signing": key is not None,
        "transport": "uart0 (CMSDK APB UART) over tcp 127.0.0.1, through qemu's chardev mux",
        **flown,
        "firmware_status_counters": board,
        "stack_high_water_bytes": board.get("stack_hw"),
        "uart_rx_overruns": board.get("rx_ovr"),
        **footprint(image.with_suffix(".map"), LINKER_SCRIPT),
        "qemu_exit_codes": link.fw.exit_codes,
        "image": str(image),
    }
    if count_steps:
        report["instructions_per_step"] = count_instructions(
            image, reference, task, seed, count_steps, sysid, failsafe_ms, key)
    report["trace"] = {"position_enu": trace.position.tolist(), "pwm": trace.pwm.tolist()}
    return report
