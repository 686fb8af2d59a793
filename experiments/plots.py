"""Figures shared by the experiments (matplotlib, Agg; mm/bar only here at the edge)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_trial(trial, path: str | Path, *, title: str = "", target=None) -> Path:
    """Target vs actual, deviation and line pressures of one trial (paper Fig. 5 style)."""
    y = trial.x_slave_true if trial.x_slave_true is not None else trial.x_slave
    r = trial.u if target is None else target
    fig, ax = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    ax[0].plot(trial.t, r * 1e3, "k--", lw=1, label="target u")
    ax[0].plot(trial.t, trial.x_master * 1e3, lw=1, label="master")
    ax[0].plot(trial.t, y * 1e3, lw=1, label="slave")
    ax[0].set_ylabel("position [mm]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(trial.t, (y - r) * 1e3, lw=1)
    ax[1].set_ylabel("slave - target [mm]")
    if trial.p_A is not None:
        ax[2].plot(trial.t, trial.p_A / 1e5, lw=1, label="line A (annulus)")
        ax[2].plot(trial.t, trial.p_B / 1e5, lw=1, label="line B (bore)")
        ax[2].axhline(10.0, color="r", lw=0.8, ls=":", label="rated 10 bar")
        ax[2].legend(loc="upper right", fontsize=8)
    ax[2].set_ylabel("pressure [bar]")
    ax[2].set_xlabel("t [s]")
    if title:
        ax[0].set_title(title)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def save(fig, path: str | Path) -> Path:
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_trial", "plt", "save", "np"]
