"""PX4 SITL as a real process: stage the module, build, start headless with SIH, stop.

PX4's MAVLink links send to 127.0.0.1 only (its `mavlink start` lines in
ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink carry no -p/-t: "MAVLink only on localhost");
we talk to it on 127.0.0.1 and nothing else. The module is staged at one fixed place inside
the PX4 tree's build folder, copying only files whose bytes changed, so switching policies
recompiles the module and not PX4 (a new EXTERNAL_MODULES_LOCATION would regenerate every uORB
header and rebuild everything). Beware: PX4's Makefile deletes build/px4_sitl_default when a
CMake configure fails, so a module whose CMakeLists.txt does not configure costs a full build.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from quadpilot.export.px4.generate import MODULE, write_module

STAGE = Path("build") / "quadpilot_external"
BUILD = Path("build") / "px4_sitl_default"
SIM_MODEL = "sihsim_quadx"
PERSISTED_PARAMS = ("parameters.bson", "parameters_backup.bson")
"""Where PX4 SITL keeps parameters across boots, in its working folder (rcS: param select)."""
OFFBOARD_PORT = 14540
"""PX4's API/offboard link sends here (+ instance); px4-rc.mavlink."""


class Px4Error(RuntimeError):
    """PX4 could not be built, started or flown; one line."""


def check_tree(px4_dir) -> Path:
    px4_dir = Path(px4_dir)
    if not (px4_dir / "boards" / "px4" / "sitl" / "default.px4board").is_file():
        raise Px4Error(f"--px4 {str(px4_dir)!r} is not a PX4-Autopilot tree "
                       f"(no boards/px4/sitl/default.px4board)")
    return px4_dir.resolve()


def px4_revision(px4_dir: Path) -> str:
    out = subprocess.run(["git", "-C", str(px4_dir), "log", "-1", "--format=%H %cs"],
                         capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def build(px4_dir: Path, files: dict[str, bytes], log_path: Path, build_python: str | None) -> Path:
    """Stage the module and run `make px4_sitl_default EXTERNAL_MODULES_LOCATION=...`."""
    stage = px4_dir / STAGE
    write_module(files, stage)
    env = dict(os.environ)
    if build_python:
        env["PATH"] = str(Path(build_python).absolute().parent) + os.pathsep + env["PATH"]
    cmd = ["make", "-C", str(px4_dir), "px4_sitl_default", f"EXTERNAL_MODULES_LOCATION={stage}"]
    with open(log_path, "w") as log:
        result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                stdin=subprocess.DEVNULL)
    if result.returncode != 0:
        raise Px4Error(f"PX4 build failed (exit {result.returncode}): see {log_path}")
    binary = px4_dir / BUILD / "bin" / "px4"
    if not (px4_dir / BUILD / "bin" / f"px4-{MODULE}").exists():
        raise Px4Error(f"PX4 built without the module: no bin/px4-{MODULE} (see {log_path})")
    return binary


@dataclass
class Px4Process:
    """A running PX4 SITL instance (SIH quadrotor, headless, daemon mode)."""
    px4_dir: Path
    run_dir: Path
    instance: int
    proc: subprocess.Popen | None = None

    @property
    def build_dir(self) -> Path:
        return self.px4_dir / BUILD

    @property
    def log_path(self) -> Path:
        return self.run_dir / "px4.log"

    @property
    def mavlink_port(self) -> int:
        return OFFBOARD_PORT + self.instance

    def start(self) -> None:
        """PX4 headless with SIH, from the airframe's parameters: a reused --run-dir keeps the
        last flight's parameters in PX4's own files (a mocap flight's `EKF2_GPS_CTRL` 0 would
        fly the next GPS flight without GPS), so they are removed first."""
        for name in PERSISTED_PARAMS:
            (self.run_dir / name).unlink(missing_ok=True)
        env = dict(os.environ, PX4_SIM_MODEL=SIM_MODEL, HEADLESS="1")
        env.pop("PX4_SIM_SPEED_FACTOR", None)   # SIH in real time (1.0x)
        cmd = ["./bin/px4", "-d", "-i", str(self.instance), "-w", str(self.run_dir), "-s",
               "etc/init.d-posix/rcS", str(self.build_dir / "etc")]
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, cwd=self.build_dir, env=env, stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     start_new_session=True)

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.is_file() else ""

    def wait_for_log(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        regex = re.compile(pattern)
        while time.monotonic() < deadline:
            m = regex.search(self.log_text())
            if m:
                return m
            if self.proc is not None and self.proc.poll() is not None:
                raise Px4Error(f"PX4 exited with status {self.proc.returncode} "
                               f"(see {self.log_path})")
            time.sleep(0.2)
        raise Px4Error(f"PX4 did not log {pattern!r} within {timeout_s:g} s (see {self.log_path})")

    def command(self, *args: str, timeout_s: float = 20.0) -> str:
        """Run a PX4 shell command through its client (bin/px4-NAME --instance N ...)."""
        name, *rest = args
        cmd = [f"./bin/px4-{name}", "--instance", str(self.instance), *rest]
        out = subprocess.run(cmd, cwd=self.build_dir, capture_output=True, text=True,
                             timeout=timeout_s, stdin=subprocess.DEVNULL)
        if out.returncode != 0:
            raise Px4Error(f"PX4 command {' '.join(args)!r} failed: "
                           f"{(out.stdout + out.stderr).strip().splitlines()[-1:]}")
        return out.stdout

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self._log.close()
        self.proc = None
