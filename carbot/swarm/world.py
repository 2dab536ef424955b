"""The swarm's room: a scene's walls and column with N cars at seeded random start poses.

Only the room and the column of the scene file are kept: its clutter and its
cars go, so that the swarm measures the formation, not perception in a
cluttered room.
"""

from __future__ import annotations

import numpy as np

from carbot.errors import UserError
from carbot.kinematics.geometry import rectangle
from carbot.world import Scene, load_scene
from carbot.world.generate import random_car_poses

# Default rooms: the paper's lab for its square; the wedge (4.8 m wide) and the T need more room.
ROOMS = {"square4": "lab6x5"}
DEFAULT_ROOM = "room10x8"
COLUMN_MARGIN = 0.30  # m kept free around the column at the start, beyond the cars' own clearance


def room_for(formation: str) -> str:
    return ROOMS.get(formation, DEFAULT_ROOM)


def swarm_scene(room: str, cars: int, seed: int) -> Scene:
    """The room of scene file `room` (a rectangle) with cars c0..c{N-1} at random poses from `seed`."""
    base = load_scene(room)
    size = base.config.room.size
    if size is None:
        raise UserError(f"scene {room!r}: the swarm needs a rectangular room (room.size)")
    column = rectangle(base.column_centre, base.config.column.size + 2 * COLUMN_MARGIN,
                       base.config.column.size + 2 * COLUMN_MARGIN, base.config.column.yaw)
    poses = random_car_poses(size[0], size[1], cars, np.random.default_rng(seed), taken=[column])
    if len(poses) < cars:
        raise UserError(f"scene {room!r}: no room for {cars} cars (placed {len(poses)})")
    return Scene.from_dict({"room": {"size": list(size)}, "column": base.config.column.__dict__,
                            "cars": [{"name": f"c{i}", "pose": pose} for i, pose in enumerate(poses)]},
                           source=f"swarm({room}, {cars} cars, seed {seed})")
