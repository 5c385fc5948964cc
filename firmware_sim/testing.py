"""Helpers for the firmware and SITL tests: an exported random policy, the built firmware, and a
harness that talks raw MAVLink to one firmware process (always stopped on exit)."""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.build import firmware_binary
from quadpilot.firmware_sim.link import Firmware, LOOPBACK, MavEndpoint, mav
from quadpilot.firmware_sim.sitl import odometry_msg, target_msg

HOVER_TARGET_ENU = (0.0, 0.0, 1.7)


def exported_policy(layout: str = "base") -> Path:
    """A random-weight checkpoint (no trained policy is needed) exported to ONNX + C, once per
    layout (`exported_policy()` and `exported_policy("base")` are the same folder)."""
    return _exported_policy(layout)


@functools.lru_cache(maxsize=None)
def _exported_policy(layout: str) -> Path:
    from quadpilot.export.c_export import export_c
    from quadpilot.export.onnx_export import export_onnx
    from quadpilot.train.checkpoint import random_checkpoint
    root = Path(tempfile.mkdtemp(prefix="quadpilot-sitl-policy-"))
    atexit.register(shutil.rmtree, root, True)
    random_checkpoint(root / "ckpt.pt", seed=0, layout=layout)
    onnx_path = export_onnx(root / "ckpt.pt", root / "policy.onnx")[0]
    export_c(onnx_path, root)
    return root


SANITIZE_ENV = "QUADPILOT_FW_SANITIZE"


def built_firmware(sanitize: bool | None = None, layout: str = "base") -> Path:
    """The firmware for exported_policy(); QUADPILOT_FW_SANITIZE=1 selects the ASan+UBSan build."""
    if sanitize is None:
        sanitize = os.environ.get(SANITIZE_ENV, "") not in ("", "0")
    return _built_firmware(sanitize, layout)


@functools.lru_cache(maxsize=None)
def _built_firmware(sanitize: bool, layout: str) -> Path:
    return firmware_binary(exported_policy(layout), sanitize=sanitize)


def hover_odometry(dz: float = 0.0) -> frames.OdometryFields:
    return frames.sim_state_to_odometry([0.0, 0.0, 1.7 + dz], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0])


class FirmwareHarness:
    """One firmware process and a MAVLink endpoint as its peer."""

    def __init__(self, binary=None, sysid: int = 1, failsafe_ms: int = 200,
                 signing_key: bytes | None = None, signing_key_file=None):
        binary = binary or built_firmware()  # first: a signing timestamp taken before a long
        self.ep = MavEndpoint(sysid, signing_key)  # build would be refused as a minute old
        self.fw = Firmware(binary, self.ep.port, sysid, failsafe_ms, signing_key_file)
        self.counters: dict = {}

    def __enter__(self) -> "FirmwareHarness":
        self.fw.start()
        self.ep.peer = (LOOPBACK, self.fw.port)
        return self

    def __exit__(self, *exc) -> None:
        self.counters = self.fw.stop()
        self.ep.close()
        if exc[0] is None:  # a sanitizer report aborts the firmware: never a silent pass
            assert self.fw.exit_codes == [0], (self.fw.exit_codes, self.fw.stderr[-2000:])

    def step_bytes(self, time_usec: int, odo: frames.OdometryFields | None = None,
                   target_enu=HOVER_TARGET_ENU, target_sysid: int | None = None,
                   encoder: MavEndpoint | None = None) -> bytes:
        enc = encoder or self.ep
        odo = odo or hover_odometry()
        tgt = target_msg(time_usec // 1000, frames.target_enu_to_ned(target_enu),
                         self.ep.sysid if target_sysid is None else target_sysid)
        return enc.encode(tgt) + enc.encode(odometry_msg(time_usec, odo))

    def send(self, data: bytes) -> None:
        self.ep.send(data)

    def collect(self, duration_s: float, until=None) -> list:
        """Decoded messages from the firmware for duration_s (or until `until(msg)` is true)."""
        out, end = [], time.perf_counter() + duration_s
        while (left := end - time.perf_counter()) > 0:
            for m in self.ep.recv(left) or ():
                out.append(m)
                if until is not None and until(m):
                    return out
        return out

    def controls_for(self, time_usec: int, timeout_s: float = 1.0):
        """The HIL_ACTUATOR_CONTROLS answering time_usec, or None within timeout_s."""
        def match(m):
            return (m.get_msgId() == mav.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
                    and m.time_usec == time_usec)
        msgs = self.collect(timeout_s, match)
        return msgs[-1] if msgs and match(msgs[-1]) else None


def pwm_bits(msg) -> np.ndarray:
    return np.array(msg.controls[:4], dtype=np.float32).view(np.uint32)
