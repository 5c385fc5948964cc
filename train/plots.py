"""Figures like the thesis's: 3D path, per-axis position vs reference, motor PWM over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from quadpilot.sim.flight import FlightTrace

plt.switch_backend("Agg")  # files only, never a window


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_flight(trace: FlightTrace, out_dir: str | Path, name: str, title: str) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.arange(len(trace.position)) / trace.control_hz
    files = []

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*trace.position.T, label="quadrotor", color="tab:blue")
    ax.plot(*trace.target.T, label="reference", color="tab:orange", linestyle="--")
    ax.scatter(*trace.position[0], color="tab:green", label="start")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_zlabel("z [m]")
    ax.set_title(f"{title}: 3D path")
    ax.legend()
    files.append(_save(fig, out / f"{name}_path3d.png"))

    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for k, axis in enumerate("xyz"):
        axes[k].plot(t, trace.position[:, k], label="quadrotor", color="tab:blue")
        axes[k].plot(t, trace.target[:, k], label="reference", color="tab:orange", linestyle="--")
        axes[k].set_ylabel(f"{axis} [m]")
        axes[k].grid(alpha=0.3)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{title}: position vs reference")
    files.append(_save(fig, out / f"{name}_axes.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    tc = np.arange(len(trace.pwm)) / trace.control_hz
    for m in range(trace.pwm.shape[1]):
        ax.plot(tc, trace.pwm[:, m], label=f"motor {m}", linewidth=1)
    ax.set_xlabel("time [s]"), ax.set_ylabel("PWM [%]")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(ncol=4, loc="upper right")
    ax.set_title(f"{title}: motor commands")
    files.append(_save(fig, out / f"{name}_pwm.png"))
    return files
