"""Checkpoints are data: loading one never runs code from it."""

from __future__ import annotations

import subprocess
import sys

import torch

from quadpilot.base.resources import shipped_policy
from quadpilot.train.checkpoint import FORMAT, load_checkpoint


class _Payload:
    """Unpickling this object runs `touch MARKER` (what a hostile checkpoint would do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import os
        return (os.system, (f"touch {self.marker}",))


def _hostile(path, marker):
    torch.save({"format": FORMAT, "contract_hash": "x", "actor": _Payload(marker)}, path)


def test_hostile_checkpoint_is_refused_without_running_it(tmp_path):
    ck, marker, out = tmp_path / "evil.pt", tmp_path / "PWNED", tmp_path / "e.json"
    _hostile(ck, marker)
    res = subprocess.run([sys.executable, "-m", "quadpilot.cli", "eval", str(ck), "--scenario",
                          "hover", "--json", str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = [x for x in res.stderr.strip().splitlines() if not x.startswith("pybullet build time")]
    assert len(lines) == 1 and "refused without running it" in lines[0] and "system" in lines[0]
    assert not marker.exists() and not out.exists()


def test_the_guard_is_real(tmp_path):
    """The same file loaded the unsafe way does run the command: the test above can fail."""
    ck, marker = tmp_path / "evil.pt", tmp_path / "PWNED"
    _hostile(ck, marker)
    torch.load(ck, weights_only=False)
    assert marker.exists()


def test_shipped_and_fresh_checkpoints_load(tmp_path):
    from quadpilot.train.checkpoint import random_checkpoint
    assert load_checkpoint(shipped_policy())["observation"] in ("base", "integral")
    random_checkpoint(tmp_path / "r.pt", layout="integral")
    assert load_checkpoint(tmp_path / "r.pt")["observation"] == "integral"
