"""Write libFuzzer seed inputs for fuzz_datagram.c: valid step datagrams, signed and unsigned.

Usage: make_seeds.py CORPUS_DIR. The record layout is the harness's: config byte, then
[len_lo, len_hi, clock step ms, datagram]...
"""

import struct
import sys
from pathlib import Path

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.link import SIGNING_EPOCH_S, MavEndpoint, mav
from quadpilot.firmware_sim.sitl import odometry_msg, target_msg

FUZZ_KEY = bytes([0x42]) * 32
FUZZ_UNIX_S = 1700000000  # the harness's fixed wall clock


def step_datagrams(ep: MavEndpoint, n: int) -> list[bytes]:
    out = []
    for k in range(n):
        odo = frames.sim_state_to_odometry([0.1 * k, 0.0, 1.7], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0])
        t_us = (k + 1) * 50_000
        out.append(ep.encode(target_msg(t_us // 1000, frames.target_enu_to_ned([0, 0, 1.7]), 1))
                   + ep.encode(odometry_msg(t_us, odo)))
    return out


def record(datagrams: list[bytes], signing: bool, gap_ms: int = 50, stream: bool = False,
           gcs: bool = False) -> bytes:
    body = b"".join(struct.pack("<HB", len(d), gap_ms) + d for d in datagrams)
    return bytes([(1 if signing else 0) | (2 if stream else 0) | (4 if gcs else 0)]) + body


def service_datagrams(ep: MavEndpoint) -> list[bytes]:
    """What a ground station sends: parameters, commands (long and int), modes, a mission list,
    a setpoint it may not fly, and another dialect's frame (ArduPilot's AHRS, #163)."""
    m = mav
    out = [ep.encode(m.MAVLink_param_request_list_message(1, 1)),
           ep.encode(m.MAVLink_param_request_read_message(1, 1, b"QP_IDLE_MS", -1)),
           ep.encode(m.MAVLink_param_set_message(1, 1, b"QP_IDLE_MS", 5000.0, 9)),
           ep.encode(m.MAVLink_param_set_message(1, 1, b"FS_TIMEOUT_MS", 1e9, 9)),
           ep.encode(m.MAVLink_mission_request_list_message(1, 1, 0)),
           ep.encode(m.MAVLink_set_mode_message(1, 1, 6 << 16))]
    for cmd, p in ((400, (1, 0, 0)), (400, (0, 21196, 0)), (176, (1, 4, 3)), (512, (148, 0, 0)),
                   (511, (1, 500000, 0)), (520, (1, 0, 0)), (410, (0, 0, 0))):
        out.append(ep.encode(m.MAVLink_command_long_message(1, 1, cmd, 0, *p, 0, 0, 0, 0)))
        out.append(ep.encode(m.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, *p, 0, 0, 0, 0)))
    out.append(foreign_frame(163, bytes(range(28)), crc_extra=127))
    return out


def foreign_frame(msgid: int, payload: bytes, crc_extra: int) -> bytes:
    """A MAVLink 2 frame of a message common.xml lacks, with its own dialect's CRC_EXTRA."""
    from pymavlink.generator.mavcrc import x25crc
    header = bytes([len(payload), 0, 0, 0, 1, 1]) + msgid.to_bytes(3, "little")
    crc = x25crc(header + payload)
    crc.accumulate(bytes([crc_extra]))
    return b"\xfd" + header + payload + crc.crc.to_bytes(2, "little")


def main(corpus: str) -> None:
    Path(corpus).mkdir(parents=True, exist_ok=True)
    plain = MavEndpoint(1)
    signed = MavEndpoint(1, FUZZ_KEY)
    signed.encoder.mavlink.signing.timestamp = (FUZZ_UNIX_S - SIGNING_EPOCH_S) * 100_000
    seeds = {
        "plain_steps": record(step_datagrams(plain, 4), False),
        "signed_steps": record(step_datagrams(signed, 4), True),
        "plain_gap_failsafe": record(step_datagrams(plain, 2), False, gap_ms=250),
        "duplicate": record(step_datagrams(plain, 1) * 2, False),
        # The PIL image's serial stream: the same steps as one byte stream, and cut mid-frame.
        "stream_steps": record(step_datagrams(plain, 4), False, stream=True),
        "stream_signed": record(step_datagrams(signed, 4), True, stream=True),
        "stream_truncated": record([d[:len(d) // 2] + d for d in step_datagrams(plain, 3)],
                                   False, stream=True),
        "services": record(service_datagrams(plain) + step_datagrams(plain, 2), False),
        "services_gcs": record([d for pair in zip(step_datagrams(plain, 8),
                                                 service_datagrams(plain)) for d in pair],
                               False, gcs=True),
        "services_stream": record(service_datagrams(plain) + step_datagrams(plain, 2), False,
                                  stream=True),
    }
    for name, data in seeds.items():
        (Path(corpus) / f"seed_{name}").write_bytes(data)
    plain.close()
    signed.close()


if __name__ == "__main__":
    main(sys.argv[1])
