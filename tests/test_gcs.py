"""A ground station on the firmware's GCS link: pymavlink's own client lists and sets
parameters, requests AUTOPILOT_VERSION, arms, disarms and changes mode while a lockstep SITL
flight runs, which stays bit-exact; every command gets exactly one COMMAND_ACK."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from quadpilot.firmware_sim.gcs_client import PymavlinkGcs, command_cycle, mavutil
from quadpilot.firmware_sim.scenario import run_scenario
from quadpilot.firmware_sim.testing import FirmwareHarness, built_firmware, exported_policy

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
            m.set_mode_apm("GUIDED")  # MAVProxy's `mode GUIDED`: the COPTER_MODE number
            gcs.log.sent[MAV.MAV_CMD_DO_SET_MODE] += 1
            out["mode_guided"] = gcs.wait("COMMAND_ACK",
                                          cond=lambda a: a.command == MAV.MAV_CMD_DO_SET_MODE)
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
    assert hb.custom_mode == 4 and mavutil.mode_string_v10(hb) == "GUIDED"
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
    assert out["mode_guided"].result == MAV.MAV_RESULT_ACCEPTED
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


def test_every_command_gets_exactly_one_ack_during_a_bit_exact_flight():
    """One command between every two lockstep steps (243 of them, seven kinds, COMMAND_LONG and
    COMMAND_INT): each is answered by exactly one COMMAND_ACK with the expected result, nothing
    unanswered, no extra ACK after the flight; the flight stays bit-exact."""
    gcs, cycle, results = PymavlinkGcs(), command_cycle(), []

    def at(k, link):
        if k == 5:
            gcs.wait("HEARTBEAT", 3.0)
        elif 5 < k < STEPS - 1:
            c = cycle[k % len(cycle)]
            ack = gcs.command(*c.params, use_int=c.use_int)
            results.append((c.params[0], c.expected, None if ack is None else ack.result))
        elif k == STEPS - 1:
            gcs.drain(0.5)  # a second ACK for any of them would be booked here
    try:
        r = run_scenario(exported_policy(), "hover", 0.2, binary=built_firmware(),
                         through_termination=True, steps=STEPS, gcs=gcs.endpoint,
                         before_step=at)
    finally:
        gcs.close()
    assert r["bit_exact_steps"] == STEPS and r["mismatches"] == 0
    assert len(results) == STEPS - 7
    assert [res for _, _, res in results] == [exp for _, exp, _ in results]
    assert {cmd: len(res) for cmd, res in gcs.log.acks.items()} == gcs.log.sent
    assert r["firmware_counters"]["commands"] == len(results)


def test_heartbeat_names_our_modes_in_pymavlink_and_both_mode_layouts_switch_them():
    """On the ground, DO_SET_MODE with a COPTER_MODE number (pymavlink's set_mode_apm, MAVProxy
    `mode`) or PX4's main/sub mode (set_mode_px4, MAVSDK), and SET_MODE with either: the
    HEARTBEAT that follows at once names the mode in pymavlink (mode_string_v10)."""
    def heartbeat_after(h, msg, name):
        """The mode the last HEARTBEAT names, once one names `name` (or after 2 s)."""
        h.send(h.ep.encode(msg))
        got = [m for m in h.collect(2.0, until=lambda m: m.get_type() == "HEARTBEAT" and
                                    mavutil.mode_string_v10(m) == name)
               if m.get_type() == "HEARTBEAT"]
        return mavutil.mode_string_v10(got[-1]) if got else None

    custom = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    px4_loiter = (4 << 16) | (3 << 24)
    steps = [(MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0, custom, 5,
                                               0, 0, 0, 0, 0), "LOITER"),
             (MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0, custom, 6,
                                               0, 0, 0, 0, 0), "GUIDED"),
             (MAV.MAVLink_command_long_message(1, 1, MAV.MAV_CMD_DO_SET_MODE, 0, custom, 4,
                                               3, 0, 0, 0, 0), "LOITER"),
             (MAV.MAVLink_set_mode_message(1, custom, 4), "GUIDED"),
             (MAV.MAVLink_set_mode_message(1, custom, px4_loiter), "LOITER"),
             (MAV.MAVLink_set_mode_message(1, custom, 17), "LOITER"),  # BRAKE: not ours
             (MAV.MAVLink_set_mode_message(1, custom, 6 << 16), "GUIDED")]
    with FirmwareHarness() as h:
        names = [heartbeat_after(h, msg, name) for msg, name in steps]
    assert names == [name for _, name in steps]
    assert h.counters["commands_denied"] == 0


class Mavproxy:
    """MAVProxy (PyPI) as its own process, as a user runs it: --master on a loopback port the
    firmware sends to, no --out (MAVProxy forwards nowhere), no GUI modules, driven through its
    stdin (its command line); every output line is kept, with the flight step it came at."""

    def __init__(self, port: int, home):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "MAVProxy.mavproxy", "--master", f"udpin:127.0.0.1:{port}",
             "--source-system", "255", "--nowait", "--default-modules", "param,cmdlong,arm,mode",
             "--state-basedir", str(home)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=home, env={**os.environ, "HOME": str(home), "MAVLINK20": "1"})
        self.lines: list = []
        self.step = -1  # the flight step under way (before_step sets it)
        self.seen = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self.seen:
                self.lines.append((self.step, line.rstrip()))
                self.seen.notify_all()

    def expect(self, command: str | None, *texts: str, timeout_s: float = 20.0) -> int:
        """Sends command, then waits until every text has appeared in a line after it, in any
        order (with no command: in any line so far); the flight step at which the last came."""
        with self.seen:
            i = len(self.lines) if command is not None else 0
        if command is not None:
            self.proc.stdin.write(command + "\n")
            self.proc.stdin.flush()
        end, missing = time.monotonic() + timeout_s, set(texts)
        with self.seen:
            while missing:
                while i < len(self.lines) and missing:
                    k, line = self.lines[i]
                    missing = {t for t in missing if t not in line}
                    i += 1
                if missing and not self.seen.wait(max(0.0, end - time.monotonic())):
                    raise AssertionError(f"MAVProxy after {command!r}: no {sorted(missing)} "
                                         f"in {[t for _, t in self.lines[-30:]]}")
            return k if texts else self.step

    def until(self, command: str, text: str, tries: int = 10) -> int:
        """expect(command, text), the command repeated until text comes (a read-back)."""
        for _ in range(tries):
            try:
                return self.expect(command, text, timeout_s=2.0)
            except AssertionError:
                continue
        raise AssertionError(f"MAVProxy: {command!r} never printed {text!r}")

    def stop(self) -> str:
        """End of its input ends MAVProxy's command loop; terminate, then kill, if it hangs."""
        self.proc.stdin.close()
        for end in (self.proc.terminate, self.proc.kill):
            try:
                self.proc.wait(timeout=10)
                break
            except subprocess.TimeoutExpired:
                end()
        self.proc.wait(timeout=10)
        return "\n".join(t for _, t in self.lines)


ACK = "Got COMMAND_ACK: "
# Two control periods a step (25 s for 250 steps): MAVProxy on a loaded host needs over 12.5 s
# for its session, which must end inside the flight; well under the 200 ms failsafe.
PACE_S = 0.1


@pytest.mark.slow  # MAVProxy takes seconds to start; the flight is paced in real time
def test_mavproxy_fetches_sets_arms_and_names_modes_during_a_bit_exact_flight(tmp_path):
    """MAVProxy 1.8 (PyPI) as the user runs it. On the ground: it names the modes from the
    HEARTBEAT (GUIDED, LOITER) and `mode` switches between them. During a real-time flight of
    250 steps that stays bit-exact: `param fetch` completes with the whole table, `param set`
    round-trips (read back from the firmware), `arm throttle` is ACCEPTED, `disarm` and a mode
    change are DENIED, AUTOPILOT_VERSION and SYS_STATUS decode."""
    pytest.importorskip("MAVProxy", reason="MAVProxy is not installed (pip install MAVProxy)")
    from quadpilot.firmware_sim.gcs_client import free_udp_port
    from quadpilot.firmware_sim.link import GcsEndpoint
    port = free_udp_port()
    mp = Mavproxy(port, tmp_path)
    done: dict = {}

    def on_ground():
        mp.expect(None, "Detected vehicle 1:1", "Mode GUIDED", timeout_s=60.0)
        done["loiter"] = mp.expect("mode LOITER", ACK + "DO_SET_MODE: ACCEPTED", "Mode LOITER")
        done["guided"] = mp.expect("mode GUIDED", ACK + "DO_SET_MODE: ACCEPTED", "Mode GUIDED")

    def in_flight():
        done["fetch"] = mp.expect("param fetch", f"Received {len(PARAMS)} parameters")
        mp.expect("param set QP_IDLE_MS 4000")  # queued: MAVProxy prints nothing on success
        done["read_back"] = mp.until("param fetch QP_IDLE_MS", "QP_IDLE_MS = 4000.0000000")
        done["arm"] = mp.expect("arm throttle", ACK + "COMPONENT_ARM_DISARM: ACCEPTED")
        done["disarm"] = mp.expect("disarm", ACK + "COMPONENT_ARM_DISARM: DENIED")
        done["mode"] = mp.expect("mode LOITER", ACK + "DO_SET_MODE: DENIED")
        mp.expect("long REQUEST_MESSAGE 148")  # MAVProxy does not print this command's ACK
        done["version"] = mp.until("status AUTOPILOT_VERSION", "AUTOPILOT_VERSION {capabilities")
        done["sys_status"] = mp.expect("status SYS_STATUS", "SYS_STATUS {")

    session = threading.Thread(target=in_flight, daemon=True)
    start: list = []

    def before_step(k, link):
        """Step 0 waits for the ground session; then the steps are paced at PACE_S each."""
        mp.step = k
        if k == 0:   # the firmware waits for its first state: on the ground, disarmed
            on_ground()
            session.start()
            start.append(time.monotonic())
        time.sleep(max(0.0, start[0] + k * PACE_S - time.monotonic()))
    try:
        r = run_scenario(exported_policy(), "hover", 0.2, binary=built_firmware(),
                         through_termination=True, steps=STEPS, gcs=GcsEndpoint(port),
                         before_step=before_step)
        session.join(timeout=30)
    finally:
        out = mp.stop()
    assert r["bit_exact_steps"] == STEPS and r["mismatches"] == 0, r["first_mismatch"]
    assert r["end_to_end"]["positions_equal"] and r["end_to_end"]["pwm_equal"]
    # Every in-flight answer came while the flight was under way (at a step below the last).
    assert set(done) == {"loiter", "guided", "fetch", "read_back", "arm", "disarm", "mode",
                         "version", "sys_status"}, out[-3000:]
    assert done["guided"] == 0 and all(0 <= done[k] < STEPS - 1 for k in done), done
    fw = r["firmware_counters"]
    assert fw["param_sets"] == 1 and fw["commands"] == 6  # 3 mode, arm, disarm, request
    assert fw["malformed_datagrams"] == 0  # what MAVProxy sends that we lack is `unknown`


async def _mavsdk_session(system_address: str, grpc_port: int, done: dict, on_ground,
                          in_flight) -> None:
    """MAVSDK-Python (its bundled mavsdk_server, started by System.connect) connects; on the
    ground it reads the version and the flight mode; then, once on_ground() returns (the flight
    starts), it lists the parameters and arms, each booked with the flight step."""
    from mavsdk import System
    drone = System(port=grpc_port)
    await drone.connect(system_address=system_address)
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    done["version"] = await drone.info.get_version()
    async for mode in drone.telemetry.flight_mode():
        done["flight_mode"] = mode
        break
    on_ground()
    async for health in drone.telemetry.health():   # MAVSDK's reading of SYS_STATUS
        if health.is_armable:                         # PREARM_CHECK healthy: states arrive
            done["armable_at"] = in_flight()
            break
    done["params"] = await drone.param.get_all_params()
    await drone.action.arm()   # raises ActionError unless ACCEPTED
    done["armed_at"] = in_flight()


@pytest.mark.slow  # mavsdk_server takes seconds to start and discover; the flight is paced
@pytest.mark.filterwarnings("ignore:The 'mavsdk' package has been renamed")
def test_mavsdk_lists_parameters_reads_version_and_arms_during_a_bit_exact_flight(
        monkeypatch, tmp_path):
    """MAVSDK-Python 3 (PyPI `mavsdk<4`: the 4.x wheels ship no mavsdk_server) as a user runs it:
    get_version decodes AUTOPILOT_VERSION, flight_mode reads the HEARTBEAT, health reads
    SYS_STATUS (armable once states arrive), get_all_params
    returns the whole table and arm is ACCEPTED while a paced flight of 250 steps stays
    bit-exact."""
    pytest.importorskip("mavsdk", reason="MAVSDK-Python is not installed (pip install 'mavsdk<4')")
    import asyncio
    import importlib.metadata
    if int(importlib.metadata.version("mavsdk").split(".")[0]) >= 4:
        pytest.skip("mavsdk 4.x ships no mavsdk_server (pip install 'mavsdk<4')")

    from mavsdk.telemetry import FlightMode

    from quadpilot.firmware_sim.gcs_client import free_udp_port
    from quadpilot.firmware_sim.link import GcsEndpoint
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # mavsdk_server's component-metadata folder
    port, grpc_port, done = free_udp_port(), free_udp_port(), {}
    ground, flying, step = threading.Event(), threading.Event(), [-1]

    def on_ground():
        ground.set()
        flying.wait(60)

    session = threading.Thread(target=lambda: asyncio.run(asyncio.wait_for(_mavsdk_session(
        f"udpin://127.0.0.1:{port}", grpc_port, done, on_ground, lambda: step[0]), 90)),
        daemon=True)
    start: list = []

    def before_step(k, link):
        step[0] = k
        if k == 0:
            session.start()
            assert ground.wait(60), "MAVSDK never connected"
            flying.set()
            start.append(time.monotonic())
        time.sleep(max(0.0, start[0] + k * PACE_S - time.monotonic()))
    r = run_scenario(exported_policy(), "hover", 0.2, binary=built_firmware(),
                     through_termination=True, steps=STEPS, gcs=GcsEndpoint(port),
                     before_step=before_step)
    session.join(timeout=30)
    assert r["bit_exact_steps"] == STEPS and r["mismatches"] == 0, r["first_mismatch"]
    assert 0 <= done["armable_at"] <= done["armed_at"] < STEPS - 1, done
    p = done["params"]
    assert {x.name for x in p.float_params} == PARAMS and not p.int_params
    v = done["version"]
    assert (v.flight_sw_major, v.flight_sw_minor) == (0, 1)  # the project version 0.1.0
    # MAVSDK reads PX4's layout from any autopilot but ArduPilot; ours is COPTER_MODE (README
    # "Modes"), so it shows UNKNOWN: the limit this choice accepts, checked so it is seen.
    assert done["flight_mode"] == FlightMode.UNKNOWN
    assert r["firmware_counters"]["commands"] >= 1
