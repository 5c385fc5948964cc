"""Fly PX4 SITL over MAVLink (pymavlink, 127.0.0.1): take off with PX4's stock controllers,
hand over to the controller under test, fly a scenario's targets, record PX4's estimate.

Two controllers fly the same targets at the same rate: `quadpilot` (the module's external mode;
targets as DEBUG_VECT "qp_target", because this PX4 forwards SET_POSITION_TARGET_LOCAL_NED to
trajectory_setpoint only in Offboard) and `stock` (PX4's multicopter position, attitude and
rate controllers in Offboard, targets as SET_POSITION_TARGET_LOCAL_NED).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from quadpilot.firmware_sim.frames import quat_sim_to_ned_frd
from quadpilot.firmware_sim import px4_mocap
from quadpilot.firmware_sim.px4_params import Px4Param
from quadpilot.firmware_sim.px4_process import Px4Error
from quadpilot.firmware_sim.px4_scenarios import Scenario

SETPOINT_HZ = 20
"""Targets stream at the contract's control rate (sim/constants CONTROL_HZ is 20 Hz too)."""
TAKEOFF_ALT_M = 1.0
BATTERY_DRAIN_S = 600.0
"""SIM_BAT_DRAIN for the flight: PX4's simulated battery empties in 60 s by default, and a
step flight with its take-off and turn lasts longer (low battery, RTL at 16 s into it)."""
MAIN_MODE_AUTO, MAIN_MODE_OFFBOARD = 4, 6
SUB_MODE_AUTO_LOITER = 3
SUB_MODE_EXTERNAL1, FIRST_EXTERNAL_NAV_STATE = 11, 23
LOCAL_POSITION_NED, SERVO_OUTPUT_RAW, ATTITUDE, HIL_STATE_QUATERNION = 32, 36, 30, 115
_Q_SIM_YAW0 = quat_sim_to_ned_frd((0.0, 0.0, 0.0, 1.0))
SIM_YAW0_HEADING_NED_RAD = 2.0 * math.atan2(_Q_SIM_YAW0[3], _Q_SIM_YAW0[0])
"""PX4 heading of the sim's yaw 0 (body x east): +pi/2. PX4 takes off facing north; both
controllers are handed the vehicle turned to this heading, which the policies were trained
around (yaw N(0, 0.6 rad), sim/trajectories.py), so the hand-over does not begin with a 90 deg
turn (firmware_sim/PX4.md)."""
HEADING_TOLERANCE_RAD = math.radians(10.0)
"""Close enough: the policies turn the last degrees themselves (they hold -3.5 deg from any start
within +-90 deg in the sim); under load PX4's own yaw wanders past 3 deg."""
GROUND_STATION_SYSID = 245


FLIGHT_PARAMS = (
    Px4Param("MIS_TAKEOFF_ALT", TAKEOFF_ALT_M, "PX4's takeoff to the hover height"),
    Px4Param("SIM_BAT_DRAIN", BATTERY_DRAIN_S, "the simulated battery outlasts the flight"),
    Px4Param("EKF2_ACC_NOISE", 1.0, "SIH's accelerometer noise when armed is 0.5 / 1.7 / "
             "1.4 m/s^2 (sih.cpp); PX4's default 0.35, 1.0 the parameter's maximum"),
    Px4Param("EKF2_GYR_NOISE", 0.1, "SIH's gyro noise when armed is 0.14 / 0.07 / 0.03 rad/s; "
             "PX4's default 0.015, 0.1 the parameter's maximum"),
)
"""Set over MAVLink before the takeoff, the same for both controllers (firmware_sim/PX4.md)."""

MODULE_PARAMS = (
    Px4Param("IMU_GYRO_CUTOFF", 10.0, "the module samples the body rates at 20 Hz: the gyro "
             "filter's cut-off at that Nyquist frequency (PX4's default 40 Hz lets SIH's "
             "0.14 rad/s gyro noise alias into every step; PX4's rate controller runs at the "
             "gyro's rate and keeps 40 Hz)"),
)
"""Set at the hand-over to the module's mode, for the module's flights only."""


@dataclass
class FlightLog:
    """What the flight recorded: host-monotonic seconds since the hand-over, PX4's estimate
    (LOCAL_POSITION_NED), the motor outputs (SERVO_OUTPUT_RAW, as commands in [0, 1]), the
    target sent at each time, mode changes, PX4's text messages and SIH's ground truth
    (HIL_STATE_QUATERNION, a diagnostic: the verdict is on the estimate)."""
    position: list = field(default_factory=list)   # (t, x, y, z, vx, vy, vz)
    motors: list = field(default_factory=list)     # (t, m1, m2, m3, m4)
    targets: list = field(default_factory=list)    # (t, x, y, z)
    modes: list = field(default_factory=list)      # (t, main, sub)
    texts: list = field(default_factory=list)      # (t, severity, text)
    truth: list = field(default_factory=list)      # (t, lat deg, lon deg, alt m, vn, ve, vd)
    home_ned: tuple = (0.0, 0.0, 0.0)
    takeoff_s: float = 0.0


def _mavutil():
    os.environ["MAVLINK20"] = "1"  # before pymavlink is first imported (style.md)
    from pymavlink import mavutil
    return mavutil


class Px4Link:
    def __init__(self, port: int, estimate: str = "gps"):
        if estimate not in px4_mocap.ESTIMATES:
            raise ValueError(f"estimate {estimate!r}: one of {px4_mocap.ESTIMATES}")
        self.estimate = estimate
        self.mocap_origin: px4_mocap.Origin | None = None   # set: the mocap feed is on
        self.mocap_sent = 0
        self.last_truth = None
        self.last_mocap_ned = None
        self.origin_e7 = None      # PX4's GPS_GLOBAL_ORIGIN (lat, lon in 1e-7 deg)
        self.mav = _mavutil()
        self.m = self.mav.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                            source_system=GROUND_STATION_SYSID, dialect="common")
        self.log = FlightLog()
        self.t0 = time.monotonic()
        self.last_position = None
        self.mode = (0, 0)
        self.armed = False
        self.yaw = None

    def now(self) -> float:
        return time.monotonic() - self.t0

    def wait_heartbeat(self, timeout_s: float) -> None:
        if self.m.wait_heartbeat(timeout=timeout_s) is None:
            raise Px4Error(f"no HEARTBEAT from PX4 on 127.0.0.1 within {timeout_s:g} s")

    def pump(self, duration_s: float = 0.0) -> None:
        """Read every waiting message (for duration_s, at least once)."""
        end = time.monotonic() + duration_s
        while True:
            msg = self.m.recv_match(blocking=duration_s > 0, timeout=0.005)
            if msg is not None:
                self._record(msg)
            elif time.monotonic() >= end:
                return

    def _record(self, msg) -> None:
        kind, t = msg.get_type(), self.now()
        if kind == "LOCAL_POSITION_NED":
            row = (t, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            self.log.position.append(row)
            self.last_position = row
        elif kind == "SERVO_OUTPUT_RAW":
            pwm = [msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw]
            self.log.motors.append((t, *[(p - 1000) / 1000.0 for p in pwm]))
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.autopilot == 12:
            mode = ((msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF)
            self.armed = bool(msg.base_mode & self.mav.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if mode != self.mode:
                self.mode = mode
                self.log.modes.append((t, *mode))
        elif kind == "HIL_STATE_QUATERNION":   # SIH's ground truth, not the estimate
            self.log.truth.append((t, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                                   msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01))
            self.last_truth = msg
            if self.mocap_origin is not None:   # the mocap feed: this truth back as a pose
                self.last_mocap_ned = px4_mocap.send_pose(self.m.mav, self.mav.mavlink, msg,
                                                          self.mocap_origin, int(t * 1e6))
                self.mocap_sent += 1
        elif kind == "GPS_GLOBAL_ORIGIN":
            self.origin_e7 = (msg.latitude, msg.longitude)
        elif kind == "ATTITUDE":
            self.yaw = msg.yaw
        elif kind == "STATUSTEXT":
            self.log.texts.append((t, msg.severity, msg.text))

    def command(self, cmd: int, *params: float, timeout_s: float = 3.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(self.m.target_system, self.m.target_component, cmd, 0, *p)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.m.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            self._record(msg)
            if msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                return msg.result
        return None

    def set_rate(self, msg_id: int, hz: float) -> None:
        self.command(self.mav.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def param_set(self, param: Px4Param, timeout_s: float = 5.0) -> None:
        """PARAM_SET, resent each second until PX4 echoes the value in PARAM_VALUE (the
        protocol's acknowledgement): the report records parameters PX4 took, not ones asked."""
        want = param.wire_value()
        kind = (self.mav.mavlink.MAV_PARAM_TYPE_INT32 if param.is_integer
                else self.mav.mavlink.MAV_PARAM_TYPE_REAL32)
        end, resend = time.monotonic() + timeout_s, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= resend:
                self.m.mav.param_set_send(self.m.target_system, self.m.target_component,
                                          param.name.encode(), want, kind)
                resend = time.monotonic() + 1.0
            msg = self.m.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            self._record(msg)
            if (msg.get_type() == "PARAM_VALUE" and msg.param_id.rstrip("\x00") == param.name
                    and msg.param_value == want):
                return
        raise Px4Error(f"PX4 did not confirm {param.name} = {param.value:g} within "
                       f"{timeout_s:g} s")

    def send_target(self, controller: str, ned) -> None:
        x, y, z = (float(v) for v in ned)
        if controller == "quadpilot":
            self.m.mav.debug_vect_send(b"qp_target", int(self.now() * 1e6), x, y, z)
        else:
            self.send_offboard(ned)
        self.log.targets.append((self.now(), x, y, z))

    def send_offboard(self, ned) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: position and the sim's heading (PX4's Offboard)."""
        x, y, z = (float(v) for v in ned)
        mask = 0b100111111000  # position and yaw (velocity, acceleration, yaw rate ignored)
        self.m.mav.set_position_target_local_ned_send(
            0, self.m.target_system, self.m.target_component, self.mav.mavlink.MAV_FRAME_LOCAL_NED,
            mask, x, y, z, 0, 0, 0, 0, 0, 0, SIM_YAW0_HEADING_NED_RAD, 0)


def _retry(link: Px4Link, what: str, action, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    result = None
    while time.monotonic() < end:
        result = action()
        if result == link.mav.mavlink.MAV_RESULT_ACCEPTED:
            return
        link.pump(1.0)
    texts = "; ".join(t for _, _, t in link.log.texts[-3:])
    raise Px4Error(f"PX4 refused {what} (last result {result}) within {timeout_s:g} s"
                   + (f": {texts}" if texts else ""))


MOCAP_AGREE_M = 0.02
"""The mocap feed is taken once PX4's estimate agrees with it this closely for 2 s."""


def start_mocap(link: Px4Link, timeout_s: float = 30.0) -> None:
    """EKF2 onto the mocap feed (px4_mocap): its parameters, the frame's origin where the
    vehicle stands, then the feed, until PX4's estimate follows it."""
    link.set_rate(HIL_STATE_QUATERNION, px4_mocap.MOCAP_HZ)
    for param in px4_mocap.MOCAP_PARAMS:
        link.param_set(param)
    end = time.monotonic() + 5.0
    while not px4_mocap.has_position(link.last_truth) and time.monotonic() < end:
        link.pump(0.1)
    if not px4_mocap.has_position(link.last_truth):
        raise Px4Error("PX4 sends no HIL_STATE_QUATERNION with SIH's position for the mocap "
                       "feed")
    origin = px4_mocap.origin_of(link.last_truth)
    want = (round(origin.lat_deg * 1e7), round(origin.lon_deg * 1e7))
    end, resend = time.monotonic() + 10.0, 0.0
    while link.origin_e7 != want:   # the origin before the first pose: EKF2 shifts its height
        if time.monotonic() >= end:  # by the origin's change once vision height is fused
            raise Px4Error(f"PX4 did not take the mocap frame's origin {want} (1e-7 deg) "
                           f"within 10 s (its origin: {link.origin_e7})")
        if time.monotonic() >= resend:
            px4_mocap.send_origin(link.m.mav, link.m.target_system, origin)
            resend = time.monotonic() + 1.0
        link.pump(0.1)
    link.mocap_origin = origin
    end, since = time.monotonic() + timeout_s, None
    while time.monotonic() < end:
        link.pump(0.1)
        est, feed = link.last_position, link.last_mocap_ned
        ok = est is not None and feed is not None and all(
            abs(e - f) < MOCAP_AGREE_M for e, f in zip(est[1:4], feed))
        since = (since or link.now()) if ok else None
        if since is not None and link.now() - since > 2.0:
            return
    raise Px4Error(f"PX4's estimate did not follow the mocap feed within {MOCAP_AGREE_M} m in "
                   f"{timeout_s:g} s (estimate {link.last_position and link.last_position[1:4]}, "
                   f"feed {link.last_mocap_ned}, {link.mocap_sent} poses sent)")


def take_off(link: Px4Link, ready_timeout_s: float = 60.0) -> None:
    """PX4's own takeoff to TAKEOFF_ALT_M (stock controllers), then hover until settled."""
    link.wait_heartbeat(30.0)
    link.set_rate(LOCAL_POSITION_NED, 50)
    link.set_rate(SERVO_OUTPUT_RAW, 50)
    link.set_rate(ATTITUDE, 20)
    link.set_rate(HIL_STATE_QUATERNION, 50)
    for param in FLIGHT_PARAMS:
        link.param_set(param)
    if link.estimate == "mocap":
        start_mocap(link)
    link.pump(1.0)
    if link.last_position is None:
        raise Px4Error("PX4 sends no LOCAL_POSITION_NED")
    nan = float("nan")
    def takeoff():
        return link.command(link.mav.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan)
    _retry(link, "takeoff", takeoff, ready_timeout_s)
    home = np.mean([r[1:4] for r in link.log.position[-10:]], axis=0)
    _retry(link, "arming", lambda: link.command(
        link.mav.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1), ready_timeout_s)
    _retry(link, "takeoff", takeoff, ready_timeout_s)  # again: arming can reset the mode to Hold
    link.log.home_ned = tuple(float(v) for v in home)
    t_arm = link.now()
    target_z = home[2] - TAKEOFF_ALT_M
    settled_since = None
    while link.now() - t_arm < 30.0:   # PX4 enters Hold (AUTO_LOITER) when its takeoff is done
        link.pump(0.1)
        z = link.last_position[3]
        ok = link.mode == (MAIN_MODE_AUTO, SUB_MODE_AUTO_LOITER) and abs(z - target_z) < 0.25
        settled_since = (settled_since or link.now()) if ok else None
        if settled_since is not None and link.now() - settled_since > 1.0:
            link.log.takeoff_s = link.now() - t_arm
            return
    raise Px4Error(f"PX4's takeoff did not reach Hold within 0.25 m of {TAKEOFF_ALT_M} m in 30 s"
                   f" (mode {link.mode}, z {link.last_position[3] - home[2]:+.2f} m from home)")


def _switch(link: Px4Link, want: tuple[int, int], stream) -> None:
    """MAV_CMD_DO_SET_MODE to `want` while `stream()` keeps its setpoints fresh."""
    result = link.command(link.mav.mavlink.MAV_CMD_DO_SET_MODE,
                          link.mav.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *want)
    end = time.monotonic() + 3.0   # the new mode shows in the next HEARTBEAT (1 Hz)
    while link.mode != want and time.monotonic() < end:
        stream()
        link.pump(1.0 / SETPOINT_HZ)
    if result != link.mav.mavlink.MAV_RESULT_ACCEPTED or link.mode != want:
        texts = "; ".join(t for _, _, t in link.log.texts[-3:])
        raise Px4Error(f"PX4 did not switch to mode {want} (ack {result}, mode {link.mode})"
                       + (f": {texts}" if texts else ""))


def _stream(link: Px4Link, seconds: float, stream) -> None:
    for _ in range(int(seconds * SETPOINT_HZ)):
        stream()
        link.pump(1.0 / SETPOINT_HZ)


def _turn(link: Px4Link, hover_ned, timeout_s: float = 30.0) -> None:
    """Offboard at the hover point until PX4's controllers hold the sim's heading for 1 s."""
    end, since = time.monotonic() + timeout_s, None
    while time.monotonic() < end:
        link.send_offboard(hover_ned)
        link.pump(1.0 / SETPOINT_HZ)
        yaw = link.yaw if link.yaw is not None else float("nan")
        off = math.remainder(yaw - SIM_YAW0_HEADING_NED_RAD, math.tau)
        ok = abs(off) < HEADING_TOLERANCE_RAD and abs(link.last_position[3] - hover_ned[2]) < 0.25
        since = (since or link.now()) if ok else None
        if since is not None and link.now() - since > 1.0:
            return
    raise Px4Error(f"PX4 did not hold heading {math.degrees(SIM_YAW0_HEADING_NED_RAD):.0f} deg "
                   f"within {timeout_s:g} s in Offboard (yaw {link.yaw})")


def hand_over(link: Px4Link, controller: str, hover_ned, mode_nav_state: int | None) -> None:
    """Offboard at the hover point facing the sim's heading (PX4's controllers), then, for the
    module, a fresh target and the switch to its mode; the clock restarts."""
    def offboard():
        link.send_offboard(hover_ned)
    _stream(link, 1.5, offboard)   # Offboard needs a setpoint stream before the switch
    _switch(link, (MAIN_MODE_OFFBOARD, 0), offboard)
    _turn(link, hover_ned)
    if controller == "quadpilot":
        for param in MODULE_PARAMS:
            link.param_set(param)

        def both():
            link.send_offboard(hover_ned)
            link.send_target(controller, hover_ned)
        _stream(link, 1.5, both)   # a fresh target for the mode's arming check
        sub = SUB_MODE_EXTERNAL1 + (mode_nav_state - FIRST_EXTERNAL_NAV_STATE)
        _switch(link, (MAIN_MODE_AUTO, sub), both)


def fly_targets(link: Px4Link, controller: str, scenario: Scenario, hover_ned) -> float:
    """Send the scenario's targets at SETPOINT_HZ; returns the hand-over time (link clock)."""
    t_switch = link.now()
    period = 1.0 / SETPOINT_HZ
    k = 0
    while True:
        t = link.now() - t_switch
        if t >= scenario.duration_s:
            return t_switch
        link.send_target(controller, np.asarray(hover_ned) + scenario.offset_ned(t))
        k += 1
        link.pump(max(0.0, t_switch + k * period - link.now()))
