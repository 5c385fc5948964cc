"""Write libFuzzer seed inputs for fuzz_datagram.c: valid step datagrams, signed and unsigned.

Usage: make_seeds.py CORPUS_DIR. The record layout is the harness's: config byte, then
[len_lo, len_hi, clock step ms, datagram]...
"""

import struct
import sys
from pathlib import Path

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.link import SIGNING_EPOCH_S, MavEndpoint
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


def record(datagrams: list[bytes], signing: bool, gap_ms: int = 50, stream: bool = False) -> bytes:
    body = b"".join(struct.pack("<HB", len(d), gap_ms) + d for d in datagrams)
    return bytes([(1 if signing else 0) | (2 if stream else 0)]) + body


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
    }
    for name, data in seeds.items():
        (Path(corpus) / f"seed_{name}").write_bytes(data)
    plain.close()
    signed.close()


if __name__ == "__main__":
    main(sys.argv[1])
