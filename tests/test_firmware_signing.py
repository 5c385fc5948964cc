"""MAVLink 2 signing on the firmware: unsigned, mis-signed and replayed messages are rejected."""

from __future__ import annotations

import os

from quadpilot.firmware_sim.link import MavEndpoint, mav
from quadpilot.firmware_sim.testing import FirmwareHarness

STEP_US = 50_000
N_EACH = 300  # per attack kind; 4 kinds -> 1,200 injected messages


def _controls(msgs):
    return [m for m in msgs if m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
            and m.time_usec != 0]


def test_signing_rejects_unsigned_missigned_and_replayed(tmp_path):
    key = os.urandom(32)
    key_file = tmp_path / "signing.key"
    key_file.write_bytes(key)
    unsigned = MavEndpoint(1)
    wrong_key = MavEndpoint(1, os.urandom(32))
    with FirmwareHarness(signing_key=key, signing_key_file=key_file) as h:
        # A correctly signed step is accepted, and the answer is signed with our key (the
        # endpoint's parser rejects anything else).
        h.send(h.step_bytes(STEP_US))
        ok = h.controls_for(STEP_US)
        assert ok is not None and ok._signed
        t = 2
        replies_expected = [STEP_US]
        for _ in range(N_EACH):
            h.send(h.step_bytes(t * STEP_US, encoder=unsigned))       # unsigned
            t += 1
            h.send(h.step_bytes(t * STEP_US, encoder=wrong_key))      # signed with another key
            t += 1
            forged = bytearray(h.step_bytes(t * STEP_US))             # our key, signature altered
            forged[-1] ^= 0x5A
            h.send(bytes(forged))
            t += 1
            good = h.step_bytes(t * STEP_US)                          # valid, then replayed
            h.send(good)
            assert h.controls_for(t * STEP_US) is not None
            replies_expected.append(t * STEP_US)
            h.send(good)
            t += 1
        tail = _controls(h.collect(0.3))
        assert [m.time_usec for m in tail] == []   # no reply to anything injected
    unsigned.close()
    wrong_key.close()
    c = h.counters
    assert c["states_accepted"] == 1 + N_EACH
    assert c["unsigned_rejected"] == N_EACH
    assert c["bad_signature_rejected"] == 2 * N_EACH
    assert c["replay_rejected"] == N_EACH
    assert c["controls_resent"] == 0  # a replay never even reached the duplicate check


def test_signed_firmware_answers_nothing_without_a_key(tmp_path):
    key_file = tmp_path / "signing.key"
    key_file.write_bytes(os.urandom(32))
    plain = MavEndpoint(1)
    with FirmwareHarness(signing_key=os.urandom(32), signing_key_file=key_file) as h:
        h.send(h.step_bytes(STEP_US, encoder=plain))
        assert h.controls_for(STEP_US, timeout_s=0.3) is None
    plain.close()
    assert h.counters["unsigned_rejected"] == 1 and h.counters["states_accepted"] == 0


def test_signing_rejects_every_unsigned_message_on_the_gcs_link_too(tmp_path):
    """A signed firmware answers a signed ground station and nothing unsigned: parameter
    requests, commands and setpoints from a GCS without the key are all rejected, counted."""
    from quadpilot.firmware_sim.gcs_client import PymavlinkGcs, mavutil
    key = os.urandom(32)
    key_file = tmp_path / "signing.key"
    key_file.write_bytes(key)
    mav2 = mavutil.mavlink
    for signed in (False, True):
        gcs = PymavlinkGcs(signing_key=key if signed else None)
        h = FirmwareHarness(signing_key=key, signing_key_file=key_file)
        h.fw.gcs = gcs.endpoint
        try:
            with h:
                gcs.master.target_system, gcs.master.target_component = 1, 1
                # udpin learns where to send from the first datagram: the heartbeat.
                assert gcs.wait("HEARTBEAT", 3.0) is not None
                params = gcs.fetch_params(timeout_s=1.0)
                ack = gcs.command(mav2.MAV_CMD_REQUEST_MESSAGE,
                                  mav2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
                gcs.master.mav.set_position_target_local_ned_send(
                    0, 1, 0, mav2.MAV_FRAME_LOCAL_NED, 0x0FF8, 1, 1, -1, 0, 0, 0, 0, 0, 0, 0, 0)
                gcs.drain(0.2)
        finally:
            gcs.close()
        c = h.counters
        if signed:
            assert len(params) == 9 and ack is not None and c["unsigned_rejected"] == 0
            assert c["gcs_setpoints_ignored"] == 1
        else:
            assert params == {} and ack is None
            assert c["unsigned_rejected"] == 3 and c["commands"] == 0
