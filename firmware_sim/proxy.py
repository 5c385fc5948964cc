"""A UDP fault-injection proxy on loopback, between the simulator and the firmware.

    sim  <->  [sim_side_port] proxy [fw_side_port]  <->  firmware

Each datagram, in either direction, is independently dropped, corrupted (one random byte
flipped), duplicated, or held back and delivered after the next one (reordering); a held
datagram that no successor releases is delivered late after hold_s. Seeded, so a failing run
can be repeated.
"""

from __future__ import annotations

import random
import select
import socket
import threading
import time
from dataclasses import dataclass

LOOPBACK = "127.0.0.1"


@dataclass(frozen=True)
class Faults:
    drop: float = 0.10
    corrupt: float = 0.01
    duplicate: float = 0.02
    reorder: float = 0.02
    hold_s: float = 0.02


class FaultProxy:
    def __init__(self, sim_port: int, faults: Faults = Faults(), seed: int = 0):
        self.sim_addr = (LOOPBACK, sim_port)
        self.fw_addr: tuple[str, int] | None = None
        self.faults = faults
        self.rng = random.Random(seed)
        self.sim_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sim_sock.bind((LOOPBACK, 0))
        self.fw_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.fw_sock.bind((LOOPBACK, 0))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._held: dict[str, tuple[float, bytes] | None] = {"to_fw": None, "to_sim": None}
        self.counters = {d: {"in": 0, "out": 0, "dropped": 0, "corrupted": 0, "duplicated": 0,
                             "reordered": 0} for d in ("to_fw", "to_sim")}

    @property
    def sim_side_port(self) -> int:
        return self.sim_sock.getsockname()[1]

    @property
    def fw_side_port(self) -> int:
        return self.fw_sock.getsockname()[1]

    def set_firmware_port(self, port: int) -> None:
        self.fw_addr = (LOOPBACK, port)

    def start(self) -> "FaultProxy":
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.sim_sock.close()
        self.fw_sock.close()

    def _send(self, direction: str, data: bytes) -> None:
        sock, addr = (
            (self.fw_sock, self.fw_addr) if direction == "to_fw" else (self.sim_sock, self.sim_addr)
        )
        if addr is None:
            return
        try:
            sock.sendto(data, addr)
            self.counters[direction]["out"] += 1
        except OSError:
            pass  # e.g. the firmware is restarting: that datagram is simply lost

    def _forward(self, direction: str, data: bytes) -> None:
        f, c, rng = self.faults, self.counters[direction], self.rng
        c["in"] += 1
        if rng.random() < f.drop:
            c["dropped"] += 1
            return
        if rng.random() < f.corrupt and data:
            buf = bytearray(data)
            i = rng.randrange(len(buf))
            buf[i] ^= rng.randrange(1, 256)
            data = bytes(buf)
            c["corrupted"] += 1
        held = self._held[direction]
        if held is None and rng.random() < f.reorder:
            self._held[direction] = (time.monotonic(), data)
            c["reordered"] += 1
            return
        self._send(direction, data)
        if rng.random() < f.duplicate:
            self._send(direction, data)
            c["duplicated"] += 1
        if held is not None:
            self._held[direction] = None
            self._send(direction, held[1])  # after its successor: reordered

    def _release_old(self) -> None:
        now = time.monotonic()
        for direction, held in self._held.items():
            if held is not None and now - held[0] >= self.faults.hold_s:
                self._held[direction] = None
                self._send(direction, held[1])

    def _run(self) -> None:
        socks = [self.sim_sock, self.fw_sock]
        while not self._stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.005)
            for s in ready:
                try:
                    data, src = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self.sim_sock and src == self.sim_addr:
                    self._forward("to_fw", data)
                elif s is self.fw_sock and src == self.fw_addr:
                    self._forward("to_sim", data)
            self._release_old()
