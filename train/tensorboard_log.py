"""`quadpilot train --tensorboard DIR`: the metrics.csv scalars as TensorBoard events.

Optional: it needs the `tensorboard` package (`pip install 'quadpilot[tensorboard]'`), which
torch's SummaryWriter writes with. Each row of metrics.csv becomes one event per column, tagged
`train/<column>`, at the row's env_steps, so TensorBoard plots the same numbers as the CSV.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from quadpilot.base.cli_args import UsageError

STEP_COLUMN = "env_steps"


def check_tensorboard() -> None:
    """Before any work: one line if the optional package is missing."""
    if importlib.util.find_spec("tensorboard") is None:
        raise UsageError("--tensorboard needs the tensorboard package: "
                         "pip install 'quadpilot[tensorboard]'")


class TensorBoardLog:
    """Writes metrics rows (dicts of metrics.csv's columns) as scalars; opened on first row."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self._writer = None

    def write(self, row: dict) -> None:
        if self._writer is None:
            from torch.utils.tensorboard import SummaryWriter
            self._writer = SummaryWriter(log_dir=str(self.folder))
        step = int(row[STEP_COLUMN])
        for key, value in row.items():
            if key != STEP_COLUMN:
                self._writer.add_scalar(f"train/{key}", float(value), step)
        self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
