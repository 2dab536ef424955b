"""A picture of a swarm run: the room (its doors and furniture), the column, every car's track and its
final outline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from carbot.formation import Formation
from carbot.kinematics.geometry import rectangle
from carbot.swarm.run import SwarmResult, Trajectories
from carbot.world import Scene


def plot_swarm(scene: Scene, trajectories: Trajectories, formation: Formation, result: SwarmResult,
               path: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 6.5))
    # The walls segment by segment: an open door is a gap, its corridor's walls beyond.
    starts, vectors = scene.walls
    ax.plot(*np.stack([starts, starts + vectors], axis=1).transpose(2, 1, 0), color="k", lw=2)
    _furniture(ax, scene)
    ax.fill(*scene.column.T, color="0.4", label="column")
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for k, name in enumerate(scene.car_names):
        track = np.array([(x, y, yaw) for _, x, y, yaw in trajectories[name]])
        colour = colours[k % 10]
        car = scene.cars[name]
        ax.plot(track[:, 0], track[:, 1], color=colour, lw=1.2)
        for (x, y, yaw), alpha in ((track[0], 0.25), (track[-1], 0.9)):  # start faint, end solid
            ax.fill(*rectangle((x, y), car.length, car.width, yaw).T, color=colour, alpha=alpha)
        ax.annotate(name, track[-1, :2], ha="center", va="center", fontsize=7)
    ends = np.array([trajectories[name][-1][1:3] for name in scene.car_names])
    placed = formation.positions - formation.positions.mean(axis=0) + ends.mean(axis=0)
    ax.plot(placed[:, 0], placed[:, 1], "k+", ms=14, mew=1.5, label=f"{formation.name} (best fit)")
    ax.set_aspect("equal")
    ax.set_xlabel("x, east (m)")
    ax.set_ylabel("y, north (m)")
    state = "converged" if result.converged else "not converged"
    ax.set_title(f"carbot swarm: {formation.name}, {result.cars} cars, seed {result.seed}: {state} after "
                 f"{result.steps} steps; shape error {result.shape_error:.2f} m", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _furniture(ax, scene: Scene) -> None:
    """The fixed things (boxes, chairs' legs, posts and bins) and the people: their paths, their legs
    where they are at the end."""
    from matplotlib.patches import Circle

    things = [block for key, block in scene.blocks if key != "column"]
    for k, block in enumerate(things):
        ax.fill(*block.T, color="tan", alpha=0.8, label="furniture" if k == 0 else None)
    for _, centre, radius in scene.circles:
        ax.add_patch(Circle(centre, radius, color="tan", alpha=0.8))
    for k, person in enumerate(scene.config.people):
        path = np.array(person.path, dtype=float).reshape(-1, 2)
        ax.plot(path[:, 0], path[:, 1], ":", color="purple", lw=1, label="people" if k == 0 else None)
    for _, centre, radius in scene.legs():
        ax.add_patch(Circle(centre, radius, color="purple"))
