"""Writing artefacts safely and saying where they came from (every stage uses these):
atomic writes, the one file digest (SHA-256) and the one package-version lookup.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` through a temp file in the same folder, fsync, then rename."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"output folder {str(path.parent)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the file ordinary permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, hex (what every artefact records of its inputs)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def package_version(name: str = "quadpilot") -> str:
    """The installed version of a distribution, "unknown" when it is not installed."""
    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"


def provenance() -> dict:
    """Versions, git revision and the command line, recorded in every artefact."""
    def git(*args) -> str:
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True,
                                  cwd=Path(__file__).resolve().parent, timeout=5).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    rev = git("rev-parse", "HEAD")
    dirty = bool(rev) and bool(git("status", "--porcelain", "--untracked-files=no"))
    return {"quadpilot": package_version("quadpilot"), "torch": package_version("torch"),
            "numpy": package_version("numpy"), "pybullet": package_version("pybullet"),
            "python": platform.python_version(), "git_revision": rev or "unknown",
            "git_dirty": dirty, "command_line": " ".join(sys.argv)}
