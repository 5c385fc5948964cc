"""The firmware process on its own: command line, input validation, counters, failsafe timing.

Each test starts the compiled quadpilot_fw and talks raw MAVLink 2 to it over loopback UDP.
"""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.link import mav
from quadpilot.firmware_sim.testing import (FirmwareHarness, built_firmware, exported_policy,
                                            hover_odometry, pwm_bits)

STEP_US = 50_000
REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_the_suite_exports_and_builds_once_however_it_asks():
    # The default argument spelled out or not is one policy folder and one firmware: a second
    # export would get a new digest, so a second ~10 s firmware build.
    assert exported_policy() == exported_policy("base") == exported_policy(layout="base")
    assert built_firmware() == built_firmware(None, "base") == built_firmware(layout="base")


def test_help_documents_every_option():
    res = subprocess.run([str(built_firmware()), "--help"], capture_output=True, text=True,
                         timeout=10)
    assert res.returncode == 0
    for opt in ("--bind", "--peer", "--sysid", "--failsafe-ms", "--signing-key"):
        assert opt in res.stdout
    assert "%%" not in res.stdout and "motors 0 %," in res.stdout  # printed as is, not a format


@pytest.mark.parametrize("args", [
    ["--bind", "0.0.0.0:0", "--peer", "127.0.0.1:9"],      # not loopback
    ["--bind", "127.0.0.1:0", "--peer", "10.0.0.1:9"],     # not loopback
    ["--bind", "127.0.0.1:0"],                             # no peer
    ["--bind", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--sysid", "0"],
    ["--bind", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--failsafe-ms", "x"],
    ["--bind", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--signing-key", "/nonexistent"],
])
def test_bad_command_lines_exit_2(args):
    res = subprocess.run([str(built_firmware()), *args], capture_output=True, text=True,
                         timeout=10)
    assert res.returncode == 2
    assert "quadpilot_fw:" in res.stderr


def test_valid_step_is_answered_with_echoed_time_and_heartbeat():
    with FirmwareHarness() as h:
        h.send(h.step_bytes(STEP_US))
        msg = h.controls_for(STEP_US)
        assert msg is not None
        assert msg.get_srcSystem() == 1
        assert msg.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        pwm = np.array(msg.controls[:4], dtype=np.float32)
        assert np.all(np.isfinite(pwm)) and np.all((pwm >= 0) & (pwm <= 100))
        assert all(c == 0.0 for c in msg.controls[4:])
        hb = h.collect(1.5, lambda m: m.get_msgId() == mav.MAVLINK_MSG_ID_HEARTBEAT)
        assert hb and hb[-1].get_msgId() == mav.MAVLINK_MSG_ID_HEARTBEAT
        assert hb[-1].type == mav.MAV_TYPE_QUADROTOR
    assert h.counters["states_accepted"] == 1 and h.counters["controls_sent"] == 1


def _nonfinite(field: str, value: float) -> frames.OdometryFields:
    o = hover_odometry()
    arrays = {"pos": o.pos_ned.copy(), "q": o.q_wxyz.copy(), "vel": o.vel_frd.copy(),
              "rates": o.rates_frd.copy()}
    arrays[field][1] = value
    return frames.OdometryFields(arrays["pos"], arrays["q"], arrays["vel"], arrays["rates"])


def test_invalid_states_are_dropped_counted_and_never_answered():
    with FirmwareHarness() as h:
        h.send(h.step_bytes(1 * STEP_US, target_sysid=9))      # target for another vehicle
        h.send(h.step_bytes(2 * STEP_US))
        first = h.controls_for(2 * STEP_US)
        assert first is not None
        # NaN/Inf in each field group, newer time_usec each: none may be acted on.
        bad = [("pos", np.nan), ("q", np.nan), ("vel", np.inf), ("rates", -np.inf)]
        for i, (field, value) in enumerate(bad):
            h.send(h.step_bytes((3 + i) * STEP_US, _nonfinite(field, value)))
        h.send(h.step_bytes(1 * STEP_US))                      # older than the last accepted
        other = FirmwareHarness(sysid=7)                        # wrong system id in the header
        h.send(h.step_bytes(10 * STEP_US, encoder=other.ep))
        other.ep.close()
        h.send(h.step_bytes(2 * STEP_US))                      # duplicate: cached answer again
        msgs = h.collect(0.4)
        controls = [m for m in msgs if m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                    and m.time_usec != 0]
        assert [m.time_usec for m in controls] == [2 * STEP_US]
        assert np.array_equal(pwm_bits(controls[0]), pwm_bits(first))
    c = h.counters
    assert c["states_accepted"] == 1
    assert c["dropped_nonfinite"] == 4
    assert c["dropped_stale"] == 1
    assert c["dropped_wrong_sysid"] == 2
    assert c["dropped_target_rejected"] == 1  # its target was not for us: not flown
    assert c["dropped_duplicate"] == 1 and c["controls_resent"] == 1
    assert c["targets_dropped"] >= 6  # each target travelled with a rejected state


def _with_q(q) -> frames.OdometryFields:
    o = hover_odometry()
    return frames.OdometryFields(o.pos_ned, np.asarray(q, dtype=np.float32), o.vel_frd,
                                 o.rates_frd)


def _boundary_quaternions() -> list[np.ndarray]:
    """Zero, scaled, and float32 neighbours of the tolerance on either side, in two directions."""
    qs = [np.zeros(4), np.array([1.01, 0, 0, 0]), np.array([0.5, 0.5, 0.5, 0.5]) * 0.99,
          np.array([1.0, 0, 0, 0])]
    rng = np.random.default_rng(7)
    for tol in (2.0 ** -10, -(2.0 ** -10)):
        for direction in (np.array([1.0, 0, 0, 0]), rng.normal(size=4)):
            u = direction / np.linalg.norm(direction)
            s = np.float32(np.sqrt(1.0 + tol))
            for k in range(-3, 4):
                qs.append((u * float(s)).astype(np.float32) * np.float32(1.0 + k * 2.0 ** -23))
    return [np.asarray(q, dtype=np.float32) for q in qs]


def test_zero_and_non_unit_quaternions_are_rejected_as_the_reference_rejects_them():
    from quadpilot.firmware_sim.reference import StateRejection, state_rejection
    target = frames.target_enu_to_ned((0.0, 0.0, 1.7))
    qs = _boundary_quaternions()
    want = [state_rejection(_with_q(q), target) is None for q in qs]
    assert any(want) and not all(want)  # the set straddles the tolerance
    with FirmwareHarness() as h:
        for i, q in enumerate(qs):
            h.send(h.step_bytes((i + 1) * STEP_US, _with_q(q)))
        msgs = h.collect(0.5)
        answered = {m.time_usec for m in msgs
                    if m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS}
    got = [(i + 1) * STEP_US in answered for i in range(len(qs))]
    assert got == want
    assert h.counters["dropped_bad_quaternion"] == want.count(False)
    assert state_rejection(_with_q(np.zeros(4)), target) is StateRejection.QUATERNION


def test_a_state_whose_target_is_rejected_is_not_flown():
    from quadpilot.firmware_sim import sitl
    with FirmwareHarness() as h:
        h.send(h.step_bytes(STEP_US))
        assert h.controls_for(STEP_US) is not None
        for k, bad in ((2, np.nan), (3, np.inf)):
            tgt = sitl.target_msg(k * 50, np.array([0.0, 0.0, bad], np.float32), 1)
            h.send(h.ep.encode(tgt) + h.ep.encode(sitl.odometry_msg(k * STEP_US,
                                                                   hover_odometry())))
        assert h.controls_for(3 * STEP_US, timeout_s=0.3) is None
        h.send(h.step_bytes(4 * STEP_US))
        assert h.controls_for(4 * STEP_US) is not None
    c = h.counters
    assert c["dropped_target_rejected"] == 2 and c["states_accepted"] == 2


def test_quaternion_tolerance_is_the_firmware_header_value():
    import re
    from quadpilot.firmware_sim.reference import QUAT_NORM_SQ_TOL
    header = (REPO / "firmware_sim" / "src" / "fw_core.h").read_text()
    literal = re.search(r"#define FW_QUAT_NORM_SQ_TOL (\S+)f", header).group(1)
    assert np.float32(float.fromhex(literal)) == QUAT_NORM_SQ_TOL


def test_malformed_datagrams_are_dropped_whole():
    with FirmwareHarness() as h:
        good = h.step_bytes(STEP_US)
        flipped = bytearray(good)
        flipped[len(flipped) - 5] ^= 0xFF                     # odometry payload byte: bad CRC
        h.send(bytes(flipped))
        h.send(good[: len(good) - 3])                        # truncated
        h.send(b"\x00junk" + good)                           # junk before valid frames
        h.send(good + b"\x01")                               # junk after
        h.send(b"\xfe\x09\x00\x01\x01\x00" + bytes(11))      # MAVLink 1 framing
        msgs = h.collect(0.3)
        assert not [m for m in msgs if m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                    and m.time_usec != 0]
        h.send(h.step_bytes(STEP_US))                        # still works afterwards
        assert h.controls_for(STEP_US) is not None
    c = h.counters
    assert c["malformed_datagrams"] == 4 and c["mavlink1_frames"] == 1
    assert c["states_accepted"] == 1 and c["targets_accepted"] == 1


def test_other_dialects_are_skipped_and_mavlink1_gets_one_notice():
    """ArduPilot's AHRS (#163) before a step: skipped by its length, the step flown, nothing
    malformed. MAVLink 1 frames: dropped, one STATUSTEXT saying MAVLink 2 is required."""
    import sys
    sys.path.insert(0, str(REPO / "firmware_sim" / "fuzz"))
    from make_seeds import foreign_frame
    with FirmwareHarness() as h:
        h.send(foreign_frame(163, bytes(range(28)), crc_extra=127) + h.step_bytes(STEP_US))
        assert h.controls_for(STEP_US) is not None
        for _ in range(3):
            h.send(b"\xfe\x09\x00\x01\x01\x00" + bytes(11))
        texts = [m.text for m in h.collect(0.4)
                 if m.get_msgId() == mav.MAVLINK_MSG_ID_STATUSTEXT and "MAVLink 2" in m.text]
    assert len(texts) == 1
    c = h.counters
    assert c["foreign_dialect_frames"] == 1 and c["malformed_datagrams"] == 0
    assert c["mavlink1_frames"] == 3 and c["states_accepted"] == 1


def test_counters_are_reported_periodically():
    with FirmwareHarness() as h:
        h.send(h.step_bytes(STEP_US))
        msgs = h.collect(1.6)
        named = {m.name: m.value for m in msgs
                 if m.get_msgId() == mav.MAVLINK_MSG_ID_NAMED_VALUE_INT}
        assert named.get("st_ok") == 1 and named.get("ctl_sent") == 1
        assert "drop_nan" in named and "fs_enter" in named


def _first(msgs, pred):
    return next((m for m in msgs if pred(m)), None)


@pytest.mark.slow  # wall-clock window
def test_failsafe_within_200ms_of_last_valid_state_and_recovery():
    with FirmwareHarness() as h:
        t_last = None
        for k in range(1, 11):                               # 0.5 s of valid states at 20 Hz
            h.send(h.step_bytes(k * STEP_US))
            t_last = time.monotonic()
            assert h.controls_for(k * STEP_US) is not None
            time.sleep(max(0.0, t_last + 0.05 - time.monotonic()))
        # Non-finite states keep coming: they must not hold the failsafe off.
        stamps = {}

        def seen(m):
            mid = m.get_msgId()
            if mid == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS and m.time_usec == 0:
                stamps.setdefault("safe", time.monotonic())
            if mid == mav.MAVLINK_MSG_ID_STATUSTEXT and "FAILSAFE" in m.text:
                stamps.setdefault("text", time.monotonic())
            if mid == mav.MAVLINK_MSG_ID_HEARTBEAT and m.system_status == mav.MAV_STATE_CRITICAL:
                stamps.setdefault("hb", time.monotonic())
            return len(stamps) == 3
        h.send(h.step_bytes(11 * STEP_US, _nonfinite("q", np.nan)))
        msgs = h.collect(1.0, seen)
        assert set(stamps) == {"safe", "text", "hb"}, stamps
        delay_ms = (stamps["safe"] - t_last) * 1e3
        # Safe output no earlier than the failsafe time and within one control period after.
        assert 195.0 <= delay_ms <= 250.0, delay_ms
        safe = _first(msgs, lambda m: m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                      and m.time_usec == 0)
        assert list(safe.controls[:4]) == [0.0] * 4
        assert not safe.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        # The next valid state ends the failsafe.
        h.send(h.step_bytes(20 * STEP_US))
        msgs = h.collect(1.0, lambda m: m.get_msgId() == mav.MAVLINK_MSG_ID_STATUSTEXT)
        assert _first(msgs, lambda m: m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                      and m.time_usec == 20 * STEP_US) is not None
        assert "cleared" in msgs[-1].text
    assert h.counters["failsafe_entries"] >= 1


@pytest.mark.slow  # wall-clock window
def test_configurable_failsafe_time():
    with FirmwareHarness(failsafe_ms=80) as h:
        h.send(h.step_bytes(STEP_US))
        t_last = time.monotonic()
        assert h.controls_for(STEP_US) is not None
        msgs = h.collect(1.0, lambda m: m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                         and m.time_usec == 0)
        assert msgs and msgs[-1].time_usec == 0
        assert 75.0 <= (time.monotonic() - t_last) * 1e3 <= 80.0 + 50.0


def test_sysid_option_sets_our_id_and_the_one_we_accept():
    with FirmwareHarness(sysid=42) as h:
        h.send(h.step_bytes(STEP_US))
        msg = h.controls_for(STEP_US)
        assert msg is not None and msg.get_srcSystem() == 42
        h.send(h.step_bytes(2 * STEP_US, target_sysid=1))  # target addressed to vehicle 1
        # Datagrams are handled in order: once step 3 is answered, step 2 has been judged.
        h.send(h.step_bytes(3 * STEP_US))
        assert h.controls_for(3 * STEP_US) is not None
    assert h.counters["dropped_wrong_sysid"] == 1
