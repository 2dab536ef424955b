"""A picture of a simulation, as the paper's Figure 2 shows it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from carbot.formation import Formation
from carbot.sim.points import SimResult


def plot_run(result: SimResult, formation: Formation, path: str | Path, title: str = "") -> None:
    """Trajectories with opacity growing over time, speed and error per agent over iterations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos = result.positions
    steps, count = pos.shape[0] - 1, pos.shape[1]
    colours = plt.get_cmap("tab10")(np.arange(count) % 10)
    fig, (ax_xy, ax_speed, ax_err) = plt.subplots(1, 3, figsize=(15, 4.8))

    for i in range(count):
        for k in range(steps):
            alpha = 0.15 + 0.85 * (k + 1) / max(steps, 1)
            ax_xy.plot(pos[k:k + 2, i, 0], pos[k:k + 2, i, 1], color=colours[i], alpha=alpha, lw=1.5)
        ax_xy.plot(*pos[0, i], "o", color=colours[i], alpha=0.3, ms=5)
        ax_xy.plot(*pos[-1, i], "o", color=colours[i], ms=8, label=f"agent {i}")
    placed = formation.positions - formation.positions.mean(axis=0) + pos[-1].mean(axis=0)
    ax_xy.plot(placed[:, 0], placed[:, 1], "k+", ms=14, mew=1.5, label="formation (best fit)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x, east (m)")
    ax_xy.set_ylabel("y, north (m)")
    ax_xy.set_title("trajectories (opacity grows with time)")
    ax_xy.legend(fontsize=7, loc="best")

    iterations = np.arange(1, steps + 1)
    for i in range(count):
        ax_speed.plot(iterations, result.speeds[:, i], color=colours[i], lw=1.2)
        ax_err.plot(iterations, result.costs[:, i], color=colours[i], lw=1.2)
    ax_speed.set_xlabel("iteration")
    ax_speed.set_ylabel("speed q_r (m/s)")
    ax_speed.set_title("speed per agent")
    ax_err.set_xlabel("iteration")
    ax_err.set_ylabel("D to own target")
    ax_err.set_yscale("log")
    ax_err.set_title("position error per agent")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
