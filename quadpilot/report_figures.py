"""The report's PNG figures (matplotlib, Agg), numbered like the thesis's chapter-5 figures.

A flight is a dict with "position" (T+1, 3), "target" (T+1, 3) and "pwm" (T, 4), as stored in a
run's traces.npz; times are in seconds at the 20 Hz control rate.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.ticker import MaxNLocator
import numpy as np
from scipy import stats

from quadpilot.sim.constants import CONTROL_HZ
from quadpilot.sim.vec_env import EPISODE_STEPS

plt.switch_backend("Agg")  # files only, never a window

AXES = "xyz"
EPISODE_S = EPISODE_STEPS / CONTROL_HZ  # every time axis spans the whole 12.5 s episode
REFERENCE = {"color": "black", "linestyle": "--", "linewidth": 1.2, "label": "reference"}


def save(fig, path: Path) -> str:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)  # atomic: a reader never sees half a PNG
    return path.name


def _time(n: int) -> np.ndarray:
    return np.arange(n) / CONTROL_HZ


def flights_figure(title: str, flights: list[tuple[str, dict]], extra_rows: int = 0):
    """3D path (left) and x, y, z against time (right) for several flights over one reference.
    Returns (fig, spare axes) so callers can add rows below (PWM, speed)."""
    fig = plt.figure(figsize=(13, 6 + 2.4 * extra_rows), layout="constrained")
    rows = 3 + extra_rows
    grid = fig.add_gridspec(rows, 2, width_ratios=(1, 1.3))
    ax3 = fig.add_subplot(grid[0:3, 0], projection="3d")
    axes = [fig.add_subplot(grid[k, 1]) for k in range(3)]
    refs: list[list] = []  # [longest target, label of its first flight]; a terminated flight's
    for label, f in flights:  # target is a prefix of the full one, so prefixes count as the same
        tgt = f["target"]
        same = next((r for r in refs if np.array_equal(r[0][:len(tgt)], tgt[:len(r[0])])), None)
        if same is None:
            refs.append([tgt, label])
        elif len(tgt) > len(same[0]):
            same[0] = tgt
    for label, f in flights:
        pos = f["position"]
        line = ax3.plot(*pos.T, label=label, linewidth=1.2)[0]
        ax3.scatter(*pos[0], color=line.get_color(), marker="o", s=15)
        for k in range(3):
            axes[k].plot(
                _time(len(pos)), pos[:, k], color=line.get_color(), label=label, linewidth=1.2
            )
    for n, (tgt, label) in enumerate(refs):
        ref = {**REFERENCE, "linestyle": ("--", ":", "-.")[n % 3],
               "label": "reference" if len(refs) == 1 else f"reference ({label.split(', ')[-1]})"}
        ax3.plot(*tgt.T, **ref)
        for k in range(3):
            axes[k].plot(_time(len(tgt)), tgt[:, k], **ref)
    ax3.set_xlabel("x [m]"), ax3.set_ylabel("y [m]"), ax3.set_zlabel("z [m]")
    ax3.set_title("3D path (dot: start)")
    ax3.legend(fontsize=7, loc="upper left")
    for k, a in enumerate(axes):
        a.set_ylabel(f"{AXES[k]} [m]")
        a.set_xlim(0, EPISODE_S)
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="best")
    axes[2].set_xlabel("time [s]")
    extra = [fig.add_subplot(grid[3 + k, :]) for k in range(extra_rows)]
    fig.suptitle(title)
    return fig, extra


def pwm_axes(ax, pwm: np.ndarray, title: str) -> None:
    for m in range(pwm.shape[1]):
        ax.plot(_time(len(pwm)), pwm[:, m], linewidth=0.9, label=f"motor {m + 1}")
    (
        ax.set_ylim(0, 100), ax.set_xlim(0, EPISODE_S), ax.set_ylabel("PWM [%]"),
        ax.set_xlabel("time [s]")
    )
    (
        ax.grid(alpha=0.3), ax.legend(ncol=4, fontsize=7, loc="upper right"),
        ax.set_title(title, fontsize=9)
    )


def speed_norm(position: np.ndarray) -> np.ndarray:
    """|v| in m/s from positions one control step apart (finite differences)."""
    return np.linalg.norm(np.diff(position, axis=0), axis=1) * CONTROL_HZ


def learning_curves(
    path: Path, curves: dict[str, dict], threshold: float, max_return: float
) -> str:
    """curves: reward -> {"steps": (K,), "mean": (K,), "half": (K,), "n": seeds}."""
    fig, ax = plt.subplots(figsize=(9, 5))
    for reward, c in curves.items():
        line = ax.plot(c["steps"] / 1e6, c["mean"], label=f"{reward} (mean of {c['n']} seeds)")[0]
        ax.fill_between(c["steps"] / 1e6, c["mean"] - c["half"], c["mean"] + c["half"],
                        color=line.get_color(), alpha=0.2)
    ax.axhline(max_return, color="black", linewidth=1, label=f"maximum return {max_return:g}")
    ax.axhline(threshold, color="gray", linestyle=":", label=f"90 % of maximum ({threshold:g})")
    (
        ax.set_xlabel("environment steps [million]"),
        ax.set_ylabel("mean return of the last 100 episodes"),
    )
    ax.set_title("Fig. 5.1: learning curves, 95 % confidence band over seeds")
    ax.grid(alpha=0.3), ax.legend(loc="lower right")
    return save(fig, path)


def anova_diagnostics(
    path: Path, axis: str, groups: dict[str, list[float]], tukey: list[dict]
) -> str:
    """Thesis Figs. 5.17-5.19: (a) Tukey intervals, (b) residuals by reward, (c) scale-location,
    (d) normal Q-Q of the residuals."""
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    labels = [f"{t['group2']} - {t['group1']}" for t in tukey]
    for i, t in enumerate(tukey):
        ax[0, 0].errorbar(
            t["meandiff"], i, xerr=[[t["meandiff"] - t["lower"]], [t["upper"] - t["meandiff"]]],
            fmt="o", color="tab:red" if t["reject"] else "tab:blue", capsize=4
        )
    ax[0, 0].axvline(0, color="black", linestyle="--", linewidth=1)
    ax[0, 0].set_yticks(range(len(tukey)), labels), ax[0, 0].set_ylim(-0.5, len(tukey) - 0.5)
    ax[0, 0].set_xlabel(f"difference in mean steady-state error, {axis} [m]")
    ax[0, 0].set_title("(a) Tukey HSD, 95 % family-wise intervals")
    fitted, resid, names = [], [], list(groups)
    for k, name in enumerate(names):
        v = np.asarray(groups[name], float)
        fitted += [v.mean()] * len(v)
        resid += list(v - v.mean())
        ax[0, 1].scatter([k] * len(v), v - v.mean(), color="tab:blue")
    ax[0, 1].axhline(0, color="black", linewidth=1)
    ax[0, 1].set_xticks(range(len(names)), names), ax[0, 1].set_xlabel("reward (factor level)")
    ax[0, 1].set_ylabel("residual [m]"), ax[0, 1].set_title("(b) residuals by factor level")
    resid, fitted = np.array(resid), np.array(fitted)
    std = resid / (resid.std(ddof=len(names)) or 1.0)
    ax[1, 0].scatter(fitted, np.sqrt(np.abs(std)), color="tab:blue")
    (
        ax[1, 0].set_xlabel("fitted value (group mean) [m]"),
        ax[1, 0].set_ylabel("sqrt(|standardised residual|)"),
    )
    ax[1, 0].set_title("(c) scale-location")
    ax[1, 0].xaxis.set_major_locator(MaxNLocator(5))  # group means sit close together
    (osm, osr), (slope, icpt, _r) = stats.probplot(std)
    ax[1, 1].scatter(osm, osr, color="tab:blue")
    ax[1, 1].plot(osm, slope * osm + icpt, color="black", linestyle="--", label="normal fit")
    ax[1, 1].set_xlabel("theoretical quantile"), ax[1, 1].set_ylabel("standardised residual")
    ax[1, 1].set_title("(d) normal Q-Q"), ax[1, 1].legend()
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"ANOVA of the steady-state error in {axis}")
    fig.tight_layout()
    return save(fig, path)


def error_bars(path: Path, title: str, rows: dict[str, list[float]]) -> str:
    """Mean absolute steady-state error per axis, one bar group per controller."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / max(len(rows), 1)
    for i, (label, err) in enumerate(rows.items()):
        ax.bar(np.arange(3) + i * width, np.asarray(err) * 100, width, label=label)
    ax.set_xticks(np.arange(3) + width * (len(rows) - 1) / 2, list(AXES))
    ax.set_ylabel("mean |steady-state error| [cm]"), ax.set_title(title)
    ax.grid(alpha=0.3, axis="y"), ax.legend(fontsize=8)
    return save(fig, path)
