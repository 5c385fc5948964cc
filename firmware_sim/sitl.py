"""Lockstep software-in-the-loop flight: PyBullet here, the compiled firmware over MAVLink.

The firmware is a flight-engine controller (`FirmwareController`); `BitExactCheck` observes the
flight. Step k: send the target and the ODOMETRY state (time_usec = (k + 1) control periods) in one
datagram, wait for HIL_ACTUATOR_CONTROLS echoing that time_usec, step the physics with the
firmware's motor commands. A lost datagram (either way) is covered by resending after
step_timeout_s: the firmware answers a repeated time_usec with its cached answer, so it never
acts twice. After max_resends the flight stops with a RuntimeError naming the step.

Every step the Python reference controller runs on the same wire state; the firmware's
float32 motor commands are compared with it bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.link import LOOPBACK, Firmware, FirmwareLink, MavEndpoint, mav
from quadpilot.firmware_sim.reference import MessageReference, message_state
from quadpilot.sim.flight import Observer, VehicleState

F32 = np.float32
TARGET_TYPE_MASK = (  # position only: ignore velocity, acceleration, yaw and yaw rate
    mav.POSITION_TARGET_TYPEMASK_VX_IGNORE | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
NAN_COVARIANCE = [float("nan")] + [0.0] * 20  # MAVLink: NaN in the first element = unknown


def odometry_msg(time_usec: int, odo: frames.OdometryFields):
    p, q, v, w = (a.tolist() for a in (odo.pos_ned, odo.q_wxyz, odo.vel_frd, odo.rates_frd))
    return mav.MAVLink_odometry_message(
        time_usec, mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD, p[0], p[1], p[2], q,
        v[0], v[1], v[2], w[0], w[1], w[2], NAN_COVARIANCE, NAN_COVARIANCE, 0,
        mav.MAV_ESTIMATOR_TYPE_NAIVE, 100)


def target_msg(time_boot_ms: int, target_ned, sysid: int):
    t = np.asarray(target_ned, dtype=F32).tolist()
    return mav.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF, sysid, 0, mav.MAV_FRAME_LOCAL_NED, TARGET_TYPE_MASK,
        t[0], t[1], t[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def hex32(a) -> list[str]:
    return [f"0x{int(u):08x}" for u in np.asarray(a, dtype=F32).view(np.uint32)]


@dataclass
class SimCounters:
    resends: int = 0
    steps_resent: int = 0
    late_steps: int = 0  # realtime: answers that came after the control period
    safe_outputs_seen: int = 0
    unmatched_controls: int = 0
    wrong_sysid: int = 0
    failsafe_status_seen: int = 0
    statustext: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class SitlLink(FirmwareLink):
    """The endpoint, the firmware process and (optionally) a fault-injection proxy between."""

    def __init__(
        self, binary, sysid: int = 1, failsafe_ms: int = 200, signing_key: bytes | None = None,
        signing_key_file=None, proxy_factory=None, gcs=None
    ):
        self.ep = MavEndpoint(sysid, signing_key)
        self.proxy = proxy_factory(self.ep.port) if proxy_factory else None
        peer_port = self.proxy.fw_side_port if self.proxy else self.ep.port
        self.fw = Firmware(binary, peer_port, sysid, failsafe_ms, signing_key_file, gcs=gcs)

    def connect(self) -> None:
        self.fw.start()
        if self.proxy:
            self.proxy.set_firmware_port(self.fw.port)
            self.proxy.start()
            self.ep.peer = (LOOPBACK, self.proxy.sim_side_port)
        else:
            self.ep.peer = (LOOPBACK, self.fw.port)

    def close(self) -> None:
        if self.proxy:
            self.proxy.stop()
        super().close()


class FirmwareController:
    """The firmware over MAVLink as a flight-engine `StateController`.

    Step k sends the target and the ODOMETRY state (time_usec = (k + 1) control periods) and
    returns the motor commands that echo that time_usec. `realtime` paces the steps at the
    control rate (and counts answers later than a period); `before_step(k, link)` is a test hook."""

    def __init__(self, link: SitlLink, control_hz: int, realtime: bool = False,
                 step_timeout_s: float = 0.1, max_resends: int = 50, before_step=None):
        self.link = link
        self.realtime = realtime
        self.step_timeout_s = step_timeout_s
        self.max_resends = max_resends
        self.before_step = before_step
        self.period_us = 1_000_000 // control_hz
        self.c = SimCounters()
        self.status_counters: dict = {}
        self.rtt_s: list[float] = []
        self._t0 = time.perf_counter()

    def reset(self) -> None:
        self._t0 = time.perf_counter()

    def from_state(self, state: VehicleState) -> np.ndarray:
        k = state.step
        if self.before_step:
            self.before_step(k, self.link)
        if self.realtime:
            wait = self._t0 + k * self.period_us * 1e-6 - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        odo, target_ned = message_state(state)
        pwm, rtt = self.exchange(k, (k + 1) * self.period_us, odo, target_ned)
        self.rtt_s.append(rtt)
        if self.realtime and rtt > self.period_us * 1e-6:
            self.c.late_steps += 1
        return pwm

    def _handle(self, m, time_usec: int):
        """Returns the motor commands when m answers time_usec, else None (and books m)."""
        if m.get_srcSystem() != self.link.ep.sysid:
            self.c.wrong_sysid += 1
            return None
        mid = m.get_msgId()
        if mid == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
            if m.time_usec == time_usec:
                return np.array(m.controls[:4], dtype=F32)
            if m.time_usec == 0:
                self.c.safe_outputs_seen += 1
            else:
                self.c.unmatched_controls += 1
        elif mid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            if m.system_status == mav.MAV_STATE_CRITICAL:
                self.c.failsafe_status_seen += 1
        elif mid == mav.MAVLINK_MSG_ID_STATUSTEXT:
            self.c.statustext.append(m.text)
        elif mid == mav.MAVLINK_MSG_ID_NAMED_VALUE_INT:
            self.status_counters[m.name] = m.value
        return None

    def exchange(self, k: int, time_usec: int, odo, target_ned) -> tuple[np.ndarray, float]:
        """Send the state of step k until its controls come back -> (pwm, round trip s)."""
        ep = self.link.ep
        sysid = ep.sysid
        for attempt in range(self.max_resends + 1):
            # Encoded afresh every time: a resent signed frame must carry a new timestamp.
            data = ep.encode(target_msg(time_usec // 1000, target_ned, sysid)) + \
                ep.encode(odometry_msg(time_usec, odo))
            if attempt:
                self.c.resends += 1
            ep.send(data)
            t_send = time.perf_counter()
            deadline = t_send + self.step_timeout_s
            while True:
                left = deadline - time.perf_counter()
                if left <= 0:
                    break
                msgs = ep.recv(left)
                for m in msgs or ():
                    pwm = self._handle(m, time_usec)
                    if pwm is not None:
                        if attempt:
                            self.c.steps_resent += 1
                        return pwm, time.perf_counter() - t_send
        raise RuntimeError(
            f"the firmware sent no controls for step {k} (time_usec {time_usec}) after "
            f"{self.max_resends} resends, {self.step_timeout_s * (self.max_resends + 1):.1f} s")


class BitExactCheck(Observer):
    """Compares every motor command with the Python reference on the same wire state, bit for
    bit; keeps the count and the first mismatch with everything needed to replay it."""

    def __init__(self, reference: MessageReference, period_us: int):
        self.reference = reference
        self.period_us = period_us
        self.exact = 0
        self.mismatches = 0
        self.first_mismatch: dict | None = None

    def on_reset(self, states) -> None:
        self.reference.reset()

    def on_step(self, k: int, states, pwm: np.ndarray) -> None:
        odo, target_ned = message_state(states[0])
        want, got = self.reference.from_message(odo, target_ned), pwm[0]
        if np.array_equal(got.view(np.uint32), want.view(np.uint32)):
            self.exact += 1
            return
        self.mismatches += 1
        if self.first_mismatch is None:
            self.first_mismatch = {
                "step": k, "time_usec": (k + 1) * self.period_us,
                "firmware_pwm": got.tolist(), "reference_pwm": want.tolist(),
                "firmware_bits": hex32(got), "reference_bits": hex32(want),
                "pos_ned": odo.pos_ned.tolist(), "q_wxyz": odo.q_wxyz.tolist(),
                "vel_frd": odo.vel_frd.tolist(), "rates_frd": odo.rates_frd.tolist(),
                "target_ned": target_ned.tolist()}
