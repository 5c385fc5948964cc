"""The simulator's end of the MAVLink link, and the firmware as a managed subprocess.

Every UDP datagram is decoded with a fresh pymavlink parser: a parser that has seen a corrupted
frame can stop decoding valid ones, and over UDP each datagram holds whole frames anyway. A
datagram with any undecodable or wrongly signed frame is dropped whole, as the firmware does.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

# The v20 dialect is MAVLink 2 whatever the environment says; pymavlink's mavutil picks its
# protocol from this variable when it is imported, so anything importing it later gets v2 too.
os.environ["MAVLINK20"] = "1"

LOOPBACK = "127.0.0.1"
SIM_COMPID = mav.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
SIGNING_EPOCH_S = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from here
SIGNING_KEY_LEN = 32


def signing_timestamp_now() -> int:
    return int((time.time() - SIGNING_EPOCH_S) * 100_000)


def die_with_parent() -> None:
    """Runs in the child before exec: on Linux, SIGTERM it when its parent dies, so a killed
    test run never leaves a firmware process behind."""
    import ctypes
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def read_signing_key(path) -> bytes:
    key = Path(path).read_bytes()
    if len(key) != SIGNING_KEY_LEN:
        raise ValueError(f"signing key {path} must hold exactly {SIGNING_KEY_LEN} raw bytes, "
                         f"it has {len(key)}")
    return key


class FirmwareLink:
    """What FirmwareController flies over: an endpoint `ep` and the firmware `fw`, connected on
    entering and always torn down (firmware stopped, sockets closed) on leaving, whatever
    happened. Subclasses say how to connect and what else to stop."""

    def connect(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        self.fw.stop()
        self.ep.close()

    def __enter__(self):
        try:
            self.connect()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MavEncoder:
    """What both transports' endpoints encode with: one pymavlink encoder (`mavlink`), signed
    when a key is given (the receiving side's signing state `rx_signing` then takes the same
    key), its sequence number wrapping at 256."""

    def __init__(self, sysid: int, compid: int, signing_key: bytes | None, link_id: int,
                 rx_signing):
        self.mavlink = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if signing_key is not None:
            for s in (self.mavlink.signing, rx_signing):
                s.secret_key = signing_key
                s.timestamp = signing_timestamp_now()
            self.mavlink.signing.link_id = link_id
            self.mavlink.signing.sign_outgoing = True

    def encode(self, msg) -> bytes:
        buf = bytes(msg.pack(self.mavlink))
        self.mavlink.seq = (self.mavlink.seq + 1) % 256
        return buf


class MavEndpoint:
    """A UDP socket on loopback that encodes for one peer and decodes datagram by datagram."""

    def __init__(self, sysid: int = 1, signing_key: bytes | None = None, link_id: int = 1,
                 compid: int = SIM_COMPID):
        self.sysid = sysid
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.peer: tuple[str, int] | None = None
        self.rx_signing = mav.MAVLinkSigning()  # shared by the per-datagram parsers (replays)
        self.encoder = MavEncoder(sysid, compid, signing_key, link_id, self.rx_signing)
        self.counters = {"datagrams_sent": 0, "datagrams_received": 0, "frames_received": 0,
                         "malformed_datagrams": 0, "foreign_datagrams": 0}

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def encode(self, msg) -> bytes:
        return self.encoder.encode(msg)

    def send(self, data: bytes) -> None:
        if self.peer is None:
            raise RuntimeError("MavEndpoint.send before a peer was set")
        try:
            self.sock.sendto(data, self.peer)
        except ConnectionRefusedError:
            pass  # an earlier datagram found no listener (firmware restarting): UDP loss
        self.counters["datagrams_sent"] += 1

    def decode(self, data: bytes) -> list | None:
        """All frames of one datagram, or None when any of it is malformed or wrongly signed."""
        parser = mav.MAVLink(None, srcSystem=self.sysid, srcComponent=SIM_COMPID)
        parser.signing = self.rx_signing
        try:
            msgs = parser.parse_buffer(data) or []
        except (mav.MAVError, ValueError, IndexError, TypeError):
            return None
        # parse_buffer leaves trailing garbage unparsed instead of raising: treat it as malformed.
        if parser.buf_len() != 0 or not msgs:
            return None
        return msgs

    def recv(self, timeout_s: float) -> list | None:
        """Frames of the next datagram from the peer; [] on timeout; None for a bad datagram."""
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout_s))
        if not ready:
            return []
        try:
            data, src = self.sock.recvfrom(65535)
        except ConnectionRefusedError:
            return None  # ICMP port unreachable for an earlier send: nobody was listening
        self.counters["datagrams_received"] += 1
        if self.peer is not None and src != self.peer:
            self.counters["foreign_datagrams"] += 1
            return None
        msgs = self.decode(data)
        if msgs is None:
            self.counters["malformed_datagrams"] += 1
            return None
        self.counters["frames_received"] += len(msgs)
        return msgs

    def close(self) -> None:
        self.sock.close()


@dataclass(frozen=True)
class GcsEndpoint:
    """The firmware's ground-station link (README "Routing"): a GCS listening on `port`
    (`--gcs`, e.g. MAVProxy or QGroundControl on 14550), or with `bind` a port the firmware
    listens on (`--gcs-bind`, 0: any free one, then Firmware.gcs_port), loopback only."""

    port: int
    bind: bool = False

    @classmethod
    def parse(cls, text: str) -> "GcsEndpoint":
        """`udp:PORT` or `udp:127.0.0.1:PORT` (a GCS listening), `udpin:PORT` (we listen);
        ValueError with the reason otherwise."""
        scheme, _, rest = text.partition(":")
        host, _, port = rest.rpartition(":")
        if scheme not in ("udp", "udpin") or host not in ("", LOOPBACK) or not port.isdigit():
            raise ValueError(f"expected udp:PORT, udp:{LOOPBACK}:PORT or udpin:PORT "
                             f"(loopback only), got {text!r}")
        if not (scheme == "udpin" or 1 <= int(port)) or int(port) > 65535:
            raise ValueError(f"port out of range in {text!r}")
        return cls(int(port), bind=scheme == "udpin")

    def flags(self) -> list[str]:
        return ["--gcs-bind" if self.bind else "--gcs", f"{LOOPBACK}:{self.port}"]


class Firmware:
    """quadpilot_fw as a subprocess: start() waits for its ready line, stop() returns counters."""

    def __init__(self, binary, peer_port: int, sysid: int = 1, failsafe_ms: int = 200,
                 signing_key_file=None, bind_port: int = 0, start_timeout_s: float = 10.0,
                 gcs: "GcsEndpoint | None" = None):
        self.binary = str(binary)
        self.gcs = gcs
        self.gcs_port = 0  # the firmware's own ground-station port (from its ready line)
        self.peer_port = peer_port
        self.sysid = sysid
        self.failsafe_ms = failsafe_ms
        self.signing_key_file = signing_key_file
        self.port = bind_port
        self.start_timeout_s = start_timeout_s
        self.proc: subprocess.Popen | None = None
        self.restarts = 0
        self.counters_history: list[dict] = []  # one entry per process that ran
        self.exit_codes: list[int] = []  # one per process; 0 = clean (sanitizers abort non-zero)

    def command(self) -> list[str]:
        cmd = [self.binary, "--bind", f"{LOOPBACK}:{self.port}", "--peer",
               f"{LOOPBACK}:{self.peer_port}", "--sysid", str(self.sysid),
               "--failsafe-ms", str(self.failsafe_ms)]
        if self.signing_key_file is not None:
            cmd += ["--signing-key", str(self.signing_key_file)]
        if self.gcs is not None:
            cmd += self.gcs.flags()
        return cmd

    def start(self) -> "Firmware":
        self.proc = subprocess.Popen(
            self.command(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
        ready, _, _ = select.select([self.proc.stdout], [], [], self.start_timeout_s)
        line = self.proc.stdout.readline() if ready else ""
        try:
            info = json.loads(line)
        except json.JSONDecodeError:
            info = {}
        if info.get("event") != "ready":
            err = self._kill()
            raise RuntimeError(f"firmware did not start ({' '.join(self.command())}): "
                               f"{(line + err).strip()[-500:] or 'no output'}")
        self.port = int(info["bind_port"])  # a restart binds the same port again
        self.gcs_port = int(info.get("gcs_port", 0))
        return self

    def _kill(self) -> str:
        if self.proc is None:
            return ""
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            err = ""
        self.proc = None
        return err or ""

    def stop(self, timeout_s: float = 5.0) -> dict:
        """SIGTERM, wait, and return the counters it printed ({} if it printed none)."""
        if self.proc is None:
            return {}
        proc, self.proc = self.proc, None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        counters = {}
        for line in out.splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if rec.get("event") == "counters":
                counters = rec["counters"]
        self.returncode = proc.returncode
        self.stderr = err
        self.exit_codes.append(proc.returncode)
        self.counters_history.append(counters)
        return counters

    def restart(self) -> None:
        self.stop()
        self.restarts += 1
        self.start()

    def total_counters(self) -> dict:
        """Counters summed over every process that ran (restarts included)."""
        total: dict[str, int] = {}
        for c in self.counters_history:
            for k, v in c.items():
                total[k] = total.get(k, 0) + int(v)
        return total

    def __enter__(self) -> "Firmware":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
