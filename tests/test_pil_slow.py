"""PIL, long: every scenario for 250 steps on the emulated board, the instruction count, and
hostile bytes on the serial link. Run with `pytest -m slow tests/test_pil_slow.py`."""

from __future__ import annotations

import itertools
import math
import random
import time

import numpy as np
import pytest

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.pil_link import PilLink, qemu_available
from quadpilot.firmware_sim.testing import hover_odometry
from tests.test_pil import Board

NO_QEMU = qemu_available()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(NO_QEMU is not None, reason=str(NO_QEMU))]
FLIGHTS = [("hover", 0.2), ("step", 0.2), ("recovery90", 0.2)] + [
    (s, v) for s in ("square", "sine", "line") for v in (0.2, 1.5)]


def _policy_and_image():
    from tests.test_pil import pil_policy_and_image
    return pil_policy_and_image()


@pytest.mark.parametrize("scenario,speed", FLIGHTS)
def test_pil_scenario_250_steps_bit_exact(scenario, speed):
    from quadpilot.firmware_sim.pil_flight import run_pil
    policy, _ = _policy_and_image()
    r = run_pil(policy, scenario, speed, steps=250, through_termination=True, count_steps=0)
    assert r["steps"] == 250 and r["mismatches"] == 0, r["first_mismatch"]
    assert r["end_to_end"]["positions_equal"] and r["end_to_end"]["pwm_equal"]
    assert r["stack_high_water_bytes"] <= 1024


def test_pil_instructions_per_step_counted():
    from quadpilot.firmware_sim.pil_flight import run_pil
    policy, _ = _policy_and_image()
    r = run_pil(policy, "hover", steps=30, through_termination=True, count_steps=10)
    ips = r["instructions_per_step"]
    assert ips["steps_counted"] == 10
    # The policy alone is thousands of multiply-adds; a whole step is more than that, and
    # within issue 22's figure (firmware_sim/README.md "Per-step work": about 35,000).
    assert 10_000 < ips["median"] <= 50_000 and ips["median"] <= ips["max"] < 2_000_000


def hostile_bursts(b: Board, rng: random.Random):
    """(name, bytes) that must not fault, answer or wedge the board."""
    hover = hover_odometry()
    nan_odo = frames.OdometryFields(np.array([math.nan, 0, -1.7], np.float32), hover.q_wxyz,
                                    hover.vel_frd, hover.rates_frd)
    yield "random", bytes(rng.randrange(256) for _ in range(3000))
    yield "start_markers", bytes([0xFD, 0xFF] * 400)
    # Headers that pass every early check: each false frame runs 267 bytes before its CRC
    # fails, and every byte is parsed again once per false frame it was part of.
    yield "long_false_frames", bytes([0xFD, 0xFF, 0x00] * 1500)
    good = b.step_bytes(9_000_000)
    yield "truncated", good[: len(good) // 2] + good[: len(good) // 3] + good[:70]
    flipped = bytearray(b.step_bytes(9_050_000))
    for i in rng.sample(range(len(flipped)), 8):
        flipped[i] ^= 1 << rng.randrange(8)
    yield "corrupted", bytes(flipped)
    yield "nan_state", b.step_bytes(9_100_000, odo=nan_odo)
    yield "mavlink1", bytes([0xFE, 9, 0, 1, 1, 0]) + bytes(11)


def _run_hostile(signing_key=None, unsigned_encoder=None):
    _, image = _policy_and_image()
    rng = random.Random(13)
    with PilLink(image, 1, 200, signing_key) as link:
        b = Board(link)
        t_us, period = 50_000, 50_000
        assert b.answer(b.step_bytes(t_us), t_us) is not None
        t0 = time.monotonic()
        # Encoded one at a time, as sent: a signed frame encoded early would be a replay.
        bursts = hostile_bursts(b, rng)
        if unsigned_encoder is not None:
            bursts = itertools.chain(bursts, [
                ("unsigned", b.step_bytes(9_200_000, encoder=unsigned_encoder))])
        for name, data in bursts:
            b.ep.send(data)
            b.pump(0.3)
            # Recovery within one frame: the first clean step after the garbage is answered,
            # sent once.
            t_us += period
            assert b.answer(b.step_bytes(t_us), t_us) is not None, f"no answer after {name}"
        b.pump(max(0.0, 2.5 - (time.monotonic() - t0)))
        assert not link.fw.faulted and link.fw.alive(), link.fw.stderr[-500:]
        for m in b.controls:
            assert all(math.isfinite(c) for c in m.controls[:4]), m
            assert m.time_usec < 9_000_000, "garbage got an answer"
        beats = [t for t in b.heartbeats if t >= t0]
        assert len(beats) >= 2 and max(np.diff(beats), default=0) < 1.6
        report = link.board_report()
    assert not link.fw.faulted
    assert report["junk"] > 0 and report["malformed"] > 0 and report["drop_nan"] >= 1
    assert report["stack_hw"] <= 1024
    return report


def test_hostile_serial_input_never_faults_and_recovers_within_a_frame():
    r = _run_hostile()
    assert r["mav1"] >= 1


def test_signed_mode_rejects_unsigned_frames_and_recovers():
    from quadpilot.firmware_sim.link import MavEndpoint
    key = bytes(range(32))
    unsigned = MavEndpoint(1)
    try:
        r = _run_hostile(key, unsigned_encoder=unsigned)
    finally:
        unsigned.close()
    assert r["unsigned"] >= 2  # the target and the state of the unsigned step
