"""One tiny experiment shared by tests/test_experiment.py and tests/test_report.py.

Built once per pytest process (cached here), so both files read the same folder: 2 rewards x 2
seeds of one PPO update each, the integral-observation and domain-randomisation variants and the
baseline, with every evaluation and the deployment (one seed of each variant).
"""

from __future__ import annotations

import shutil
from pathlib import Path

TINY_STEPS = 4096  # one update of the 64 x 64 batch
TINY_ARGS = ["--seeds", "2", "--rewards", "rp,rpi", "--steps", str(TINY_STEPS), "--workers", "2"]
VARIANT_ARGS = ["--seeds", "1", "--rewards", "rp", "--steps", str(TINY_STEPS), "--workers", "2",
                "--variants", "integral,dr"]
"""Second call on the same folder: adds rp_seed0_integral and rp_seed0_dr (the others are done)."""
_CACHE: dict[str, Path] = {}


def tiny_experiment(tmp_path_factory) -> Path:
    if "root" not in _CACHE:
        from quadpilot.cli import main
        root = tmp_path_factory.mktemp("experiment") / "exp"
        assert main(["experiment", "thesis", "--out", str(root), *TINY_ARGS]) == 0
        assert main(["experiment", "thesis", "--out", str(root), *VARIANT_ARGS]) == 0
        _CACHE["root"] = root
    return _CACHE["root"]


def copy_experiment(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst
