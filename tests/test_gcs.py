"""A ground station on the firmware's GCS link: pymavlink's own client lists and sets
parameters, requests AUTOPILOT_VERSION, arms, disarms and changes mode while a lockstep SITL
flight runs, which stays bit-exact; every command gets exactly one COMMAND_ACK."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from quadpilot.firmware_sim.gcs_client import PymavlinkGcs, mavutil
from quadpilot.firmware_sim.scenario import run_scenario
from quadpilot.firmware_sim.testing import built_firmware, exported_policy

MAV = mavutil.mavlink
STEPS = 250
PARAMS = {"FS_TIMEOUT_MS", "SYSID_THISMAV", "QP_STATUS_MS", "QP_COUNTERS_MS", "QP_IDLE_MS",
          "QP_HASH_0", "QP_HASH_1", "QP_HASH_2", "QP_HASH_3"}
OFFBOARD = (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
HOLD = (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)


def _session(gcs: PymavlinkGcs, out: dict):
    """What a user does from a ground station, one piece per step (between lockstep steps)."""
    def at(k, link):
        m = gcs.master
        if k == 5:
            out["heartbeat"] = m.wait_heartbeat(timeout=3)
        elif k == 10:
            out["params"] = gcs.fetch_params()
        elif k == 20:
            out["set_ok"] = gcs.set_param("QP_IDLE_MS", 4000)
            out["set_range"] = gcs.set_param("QP_IDLE_MS", 10)          # below its minimum
            out["set_ro"] = gcs.set_param("SYSID_THISMAV", 9)           # read-only
            out["set_flight"] = gcs.set_param("FS_TIMEOUT_MS", 500)     # flight in progress
        elif k == 30:
            out["version_ack"] = gcs.command(MAV.MAV_CMD_REQUEST_MESSAGE,
                                             MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            out["version"] = gcs.wait("AUTOPILOT_VERSION")
            out["caps_ack"] = gcs.command(MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
            out["status_ack"] = gcs.command(MAV.MAV_CMD_REQUEST_MESSAGE,
                                            MAV.MAVLINK_MSG_ID_SYS_STATUS)
            out["sys_status"] = gcs.wait("SYS_STATUS")
        elif k == 40:
            m.arducopter_arm()
            gcs.log.sent[MAV.MAV_CMD_COMPONENT_ARM_DISARM] = 1
            out["arm"] = gcs.wait("COMMAND_ACK",
                                  cond=lambda a: a.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM)
            out["armed_hb"] = gcs.wait("HEARTBEAT", 1.0)  # sent at once after an accepted arm
            out["disarm"] = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0)  # not forced
        elif k == 50:
            m.set_mode_px4(*OFFBOARD)
            gcs.log.sent[MAV.MAV_CMD_DO_SET_MODE] = 1
            out["mode_same"] = gcs.wait("COMMAND_ACK",
                                        cond=lambda a: a.command == MAV.MAV_CMD_DO_SET_MODE)
            out["mode_hold"] = gcs.command(MAV.MAV_CMD_DO_SET_MODE, *HOLD, use_int=True)
            out["home"] = gcs.command(MAV.MAV_CMD_GET_HOME_POSITION)
            out["interval"] = gcs.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
                                          MAV.MAVLINK_MSG_ID_SYS_STATUS, 500_000)
            m.waypoint_request_list_send()
            out["mission"] = gcs.wait("MISSION_COUNT")
            # A setpoint from the ground station: counted and never flown.
            m.mav.set_position_target_local_ned_send(0, 1, 0, MAV.MAV_FRAME_LOCAL_NED, 0x0FF8,
                                                     5.0, 5.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
        elif k == STEPS - 1:
            gcs.drain(0.3)
    return at


def test_pymavlink_gcs_drives_the_firmware_while_a_flight_stays_bit_exact():
    gcs = PymavlinkGcs()
    out: dict = {}
    try:
        r = run_scenario(exported_policy(), "hover", 0.2, binary=built_firmware(),
                         through_termination=True, steps=STEPS, gcs=gcs.endpoint,
                         before_step=_session(gcs, out))
    finally:
        gcs.close()
    assert r["bit_exact_steps"] == STEPS and r["mismatches"] == 0
    assert r["end_to_end"]["positions_equal"] and r["end_to_end"]["pwm_equal"]
    hb = out["heartbeat"]
    assert hb.autopilot == MAV.MAV_AUTOPILOT_GENERIC and hb.type == MAV.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == 6 << 16
    assert out["armed_hb"].base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
    assert set(out["params"]) == PARAMS
    hash_words = [int(out["params"][f"QP_HASH_{i}"]) for i in range(4)]
    contract = sum(w << (16 * i) for i, w in enumerate(hash_words))
    assert out["set_ok"].param_value == 4000
    assert out["set_range"].param_value == 4000          # refused: the value in force
    assert out["set_ro"].param_value == 1 and out["set_flight"].param_value == 200
    v = out["version"]
    assert out["version_ack"].result == MAV.MAV_RESULT_ACCEPTED
    assert v.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert v.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    assert v.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    assert int.from_bytes(bytes(v.flight_custom_version), "big") == contract
    assert out["caps_ack"].result == MAV.MAV_RESULT_ACCEPTED
    vision = MAV.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    assert out["sys_status"].onboard_control_sensors_health & vision
    assert out["arm"].result == MAV.MAV_RESULT_ACCEPTED      # armed already
    assert out["disarm"].result == MAV.MAV_RESULT_DENIED     # in flight, not forced
    assert out["mode_same"].result == MAV.MAV_RESULT_ACCEPTED
    assert out["mode_hold"].result == MAV.MAV_RESULT_DENIED  # a flight keeps its mode
    assert out["home"].result == MAV.MAV_RESULT_UNSUPPORTED
    assert out["interval"].result == MAV.MAV_RESULT_ACCEPTED
    assert out["mission"].count == 0
    # Exactly one COMMAND_ACK for every command sent.
    acks = {cmd: len(res) for cmd, res in gcs.log.acks.items()}
    assert acks == gcs.log.sent
    fw = r["firmware_counters"]
    assert fw["gcs_setpoints_ignored"] == 1 and fw["targets_accepted"] == STEPS
    assert fw["param_sets"] == 1 and fw["param_sets_refused"] == 3
    assert fw["commands"] == sum(gcs.log.sent.values())
    assert fw["malformed_datagrams"] == 0 and fw["unknown_messages"] == 0
    assert np.isfinite(gcs.log.latency_s).all()


def _mavproxy(port: int, home) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "MAVProxy.mavproxy", "--master", f"udpin:127.0.0.1:{port}",
         "--source-system", "255", "--nowait", "--default-modules", "param,cmdlong,arm,mode",
         "--state-basedir", str(home)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=home, env={**os.environ, "HOME": str(home), "MAVLINK20": "1"})


@pytest.mark.slow  # MAVProxy takes seconds to start; the flight is paced in real time
def test_mavproxy_fetches_and_sets_parameters_during_a_bit_exact_flight(tmp_path):
    """MAVProxy 1.8 (PyPI) as the user runs it: `param fetch` completes with the whole table,
    `param set` round-trips, SYS_STATUS and AUTOPILOT_VERSION decode, while a real-time SITL
    flight runs and stays bit-exact."""
    import threading
    import time

    from quadpilot.firmware_sim.gcs_client import free_udp_port
    from quadpilot.firmware_sim.link import GcsEndpoint
    pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (pip install MAVProxy)")
    port = free_udp_port()
    proc = _mavproxy(port, tmp_path)
    script = ["param fetch", "param show QP_IDLE_MS", "param set QP_IDLE_MS 4000",
              "param show QP_IDLE_MS", "long REQUEST_MESSAGE 148", "status AUTOPILOT_VERSION",
              "status SYS_STATUS", "exit"]

    def feed():
        time.sleep(6.0)
        for line in script:
            proc.stdin.write(line + "\n")
            proc.stdin.flush()
            time.sleep(2.0)
    feeder = threading.Thread(target=feed, daemon=True)
    try:
        r = run_scenario(exported_policy(), "hover", 0.2, binary=built_firmware(),
                         through_termination=True, steps=400, realtime=True,
                         gcs=GcsEndpoint(port),
                         before_step=lambda k, link: k == 0 and feeder.start())
        feeder.join(timeout=30)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert r["bit_exact_steps"] == 400 and r["mismatches"] == 0, r["first_mismatch"]
    assert f"Received {len(PARAMS)} parameters" in out, out[-2000:]
    assert "QP_IDLE_MS       4000.0" in out, out[-2000:]
    assert "AUTOPILOT_VERSION {capabilities : " in out and "SYS_STATUS {" in out
    assert r["firmware_counters"]["param_sets"] == 1
