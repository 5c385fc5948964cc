"""The PIL firmware image under qemu-system-arm, and the simulator's end of its serial link.

qemu emulates the mps2-an386 board (Cortex-M4F); the board's UART0 is a TCP connection to a
socket this process listens on, on 127.0.0.1 only (qemu connects out to it, so there is no port
race). The firmware's configuration is a block of bytes (pil/pil_config.h) that qemu's generic
loader writes into the board's RAM before it starts; a HardFault is reported by the image on
qemu's stderr (semihosting console) and ends qemu with status 1.

Speed: qemu's model of the board's UART holds one received byte, and its socket chardev hands
it the next one only from qemu's main loop after the guest has read the last: two thread
handoffs per byte (~1,200 context switches and ~5 ms per 310-byte step). Behind qemu's chardev
multiplexer (`mux=on`) the socket's bytes queue in the mux (32 bytes), which refills the UART
at once, in the emulated CPU's thread, each time the firmware reads a byte: a burst drains
without waiting for the main loop (~300 switches, ~2 ms). The mux reads one byte value as its
command escape (`-echr`); `send` doubles that byte, which the mux passes on as one literal
byte, so the firmware receives exactly the bytes sent.

The stream endpoint has the datagram endpoint's interface (`encode`, `send`, `recv`, `sysid`,
`counters`), so the SITL flight controller drives it unchanged. What the firmware sends is
clean (TCP on loopback), so one persistent pymavlink parser decodes the whole stream; the
firmware itself is the side that must survive a hostile stream.
"""

from __future__ import annotations

import re
import select
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadpilot.firmware_sim.link import (LOOPBACK, SIM_COMPID, FirmwareLink, MavEncoder,
                                         die_with_parent, mav)

QEMU = "qemu-system-arm"
LINKER_SCRIPT = Path(__file__).resolve().parent / "pil" / "pil.ld"
CONFIG_MAGIC = 0x4C495051  # pil_config.h: "QPIL"
BOARD = ["-M", "mps2-an386", "-cpu", "cortex-m4"]
FAULT_MARK = "PIL HARDFAULT"
FIRST_COUNTER = "dgram"  # fw_core.h's first counter: each 1 Hz burst starts with it
CLOSED = "the emulated board closed its serial link (qemu exited)"
MUX_ESCAPE = 0x9B  # the mux's command escape: a byte value rare in these frames (any works)


def qemu_available() -> str | None:
    """The reason PIL flights cannot run here, or None when they can."""
    for tool in (QEMU, "arm-none-eabi-gcc"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (Debian: qemu-system-arm, gcc-arm-none-eabi)"
    return None


class StreamEndpoint:
    """A listening TCP socket on loopback; after `accept`, MAVLink over the byte stream."""

    def __init__(self, sysid: int = 1, signing_key: bytes | None = None, link_id: int = 1):
        self.sysid = sysid
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.bind((LOOPBACK, 0))
        self.listener.listen(1)
        self.conn: socket.socket | None = None
        self.parser = mav.MAVLink(None, srcSystem=sysid, srcComponent=SIM_COMPID)
        self.encoder = MavEncoder(sysid, SIM_COMPID, signing_key, link_id, self.parser.signing)
        self.counters = {"bytes_sent": 0, "bytes_received": 0, "frames_received": 0,
                         "bad_frames_received": 0}

    @property
    def port(self) -> int:
        return self.listener.getsockname()[1]

    def encode(self, msg) -> bytes:
        return self.encoder.encode(msg)

    def accept(self, timeout_s: float, alive) -> None:
        """Wait for the emulator to connect; `alive()` false (it exited) ends the wait early."""
        deadline = time.monotonic() + timeout_s
        while self.conn is None:
            left = deadline - time.monotonic()
            if left <= 0 or not alive():
                raise RuntimeError("qemu did not connect to the serial socket")
            ready, _, _ = select.select([self.listener], [], [], min(left, 0.1))
            if ready:
                conn, _ = self.listener.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.conn = conn

    def send(self, data: bytes) -> None:
        """data reaches the firmware byte for byte (escaped for qemu's mux on the way)."""
        if self.conn is None:
            raise RuntimeError("StreamEndpoint.send before the emulator connected")
        escape = bytes([MUX_ESCAPE])
        try:
            self.conn.sendall(data.replace(escape, escape * 2))
        except OSError as exc:  # reset or broken pipe: qemu is gone
            raise RuntimeError(CLOSED) from exc
        self.counters["bytes_sent"] += len(data)

    def recv(self, timeout_s: float) -> list:
        """Frames decoded from whatever bytes arrive within timeout_s ([] when none)."""
        ready, _, _ = select.select([self.conn], [], [], max(0.0, timeout_s))
        if not ready:
            return []
        try:
            data = self.conn.recv(65536)
        except OSError as exc:  # a reset: qemu exited with bytes of ours unread
            raise RuntimeError(CLOSED) from exc
        if not data:
            raise RuntimeError(CLOSED)
        self.counters["bytes_received"] += len(data)
        try:
            msgs = [m for m in self.parser.parse_buffer(data) or () if m.get_type() != "BAD_DATA"]
        except mav.MAVError:  # never seen on the clean loopback stream; counted if it happens
            self.counters["bad_frames_received"] += 1
            msgs = []
        self.counters["frames_received"] += len(msgs)
        return msgs

    def close(self) -> None:
        for s in (self.conn, self.listener):
            if s is not None:
                s.close()


def config_block(sysid: int, failsafe_ms: int, signing_key: bytes | None = None,
                 test_overflow_after: int = 0) -> bytes:
    """The firmware's configuration block (pil/pil_config.h), little-endian."""
    key = signing_key or bytes(32)
    return struct.pack("<IIIBB2x32s", CONFIG_MAGIC, failsafe_ms, test_overflow_after, sysid,
                       signing_key is not None, key)


def config_address(linker_script=LINKER_SCRIPT) -> int:
    """Where the image expects its configuration block (pil_config_block in pil.ld)."""
    m = re.search(r"^pil_config_block = (0x[0-9A-Fa-f]+);", Path(linker_script).read_text(), re.M)
    return int(m.group(1), 16)


class Qemu:
    """qemu-system-arm running one image with UART0 on a loopback socket and its configuration
    block loaded into RAM; always stopped."""

    def __init__(self, image, serial_port: int, config: bytes, extra: list[str] = ()):
        self.image = str(image)
        self.serial_port = serial_port
        self.config = config
        self.extra = list(extra)
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.proc: subprocess.Popen | None = None
        self.exit_codes: list[int] = []
        self.stderr = ""

    def command(self, config_path) -> list[str]:
        uart = f"socket,id=uart0,host={LOOPBACK},port={self.serial_port},nodelay=on,mux=on"
        path = str(config_path).replace(",", ",,")  # qemu's escape for its option separator
        loader = f"loader,file={path},addr={config_address():#x}"
        return [QEMU, *BOARD, "-nographic", "-monitor", "none",
                "-chardev", uart, "-serial", "chardev:uart0", "-echr", str(MUX_ESCAPE),
                "-semihosting-config", "enable=on,target=native", "-device", loader,
                *self.extra, "-kernel", self.image]

    def start(self) -> "Qemu":
        # The block holds the signing key: a private folder, removed when qemu stops.
        self._tmp = tempfile.TemporaryDirectory(prefix="quadpilot-pil-")
        config_path = Path(self._tmp.name) / "config.bin"
        config_path.write_bytes(self.config)
        self.proc = subprocess.Popen(
            self.command(config_path), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE, text=True,
            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 5.0) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        if self.proc is None:
            return
        proc, self.proc = self.proc, None
        if proc.poll() is None:
            proc.terminate()
        try:
            _, err = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        self.stderr += err or ""
        self.exit_codes.append(proc.returncode)

    @property
    def faulted(self) -> bool:
        return FAULT_MARK in self.stderr


class PilLink(FirmwareLink):
    """The stream endpoint and the emulator: the SITL link's shape, for FirmwareController."""

    def __init__(self, image, sysid: int = 1, failsafe_ms: int = 200,
                 signing_key: bytes | None = None, qemu_extra: list[str] = (),
                 connect_timeout_s: float = 20.0, test_overflow_after: int = 0):
        """test_overflow_after: the fault-test image's trigger (pil_main.c), 0 for none."""
        self.ep = StreamEndpoint(sysid, signing_key)
        config = config_block(sysid, failsafe_ms, signing_key, test_overflow_after)
        self.fw = Qemu(image, self.ep.port, config, qemu_extra)
        self.connect_timeout_s = connect_timeout_s

    def connect(self) -> None:
        self.fw.start()
        self.ep.accept(self.connect_timeout_s, self.fw.alive)

    def board_report(self, timeout_s: float = 2.5) -> dict:
        """Waits for the firmware's next 1 Hz NAMED_VALUE_INT burst and returns all its values
        (the fw_core counters and the board's stack_hw, rx_ovr)."""
        values: dict = {}
        deadline = time.monotonic() + timeout_s
        while "rx_ovr" not in values and (left := deadline - time.monotonic()) > 0:
            for m in self.ep.recv(left):
                if m.get_msgId() != mav.MAVLINK_MSG_ID_NAMED_VALUE_INT:
                    continue
                if m.name == FIRST_COUNTER:  # a burst starts: forget a partial one
                    values = {}
                values[m.name] = m.value
        return values

