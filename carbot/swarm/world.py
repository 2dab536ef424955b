"""The swarm's room: a scene's walls and column with N cars at seeded random start poses.

Furniture, one of FURNITURE: `none` keeps only the room and the column of
the scene file (its clutter and its cars go: the swarm measures the
formation, not perception in a cluttered room); `keep` keeps the scene
file's clutter; `random` furnishes the room from the seed
(`carbot.world.furniture`). The cars start clear of all of it, drawn from the
same seed (the furniture from a stream of its own).
"""

from __future__ import annotations

import numpy as np

from carbot.errors import UserError
from carbot.kinematics.geometry import rectangle
from carbot.world import Scene, load_scene
from carbot.world.furniture import furnish
from carbot.world.generate import random_car_poses

# Default rooms: the paper's lab for its square; the wedge (4.8 m wide) and the T need more room.
ROOMS = {"square4": "lab6x5"}
DEFAULT_ROOM = "room10x8"
COLUMN_MARGIN = 0.30  # m kept free around the column at the start, beyond the cars' own clearance
FURNITURE = ("none", "keep", "random")


def room_for(formation: str) -> str:
    return ROOMS.get(formation, DEFAULT_ROOM)


def swarm_scene(room: str, cars: int, seed: int, furniture: str = "none") -> Scene:
    """The room of scene file `room` (a rectangle) with cars c0..c{N-1} at random poses from `seed`,
    and `furniture` (FURNITURE)."""
    if furniture not in FURNITURE:
        raise UserError(f"--furniture: expected one of {', '.join(FURNITURE)}, got {furniture!r}")
    base = load_scene(room)
    size = base.config.room.size
    if size is None:
        raise UserError(f"scene {room!r}: the swarm needs a rectangular room (room.size)")
    column = rectangle(base.column_centre, base.config.column.size + 2 * COLUMN_MARGIN,
                       base.config.column.size + 2 * COLUMN_MARGIN, base.config.column.yaw)
    data = {"room": {"size": list(size)}, "column": base.config.column.__dict__}
    taken = [column]
    if furniture == "keep":
        kept = base.config
        data.update(boxes=[b.__dict__ for b in kept.boxes], posts=[p.__dict__ for p in kept.posts],
                    chairs=[c.__dict__ for c in kept.chairs], people=[p.__dict__ for p in kept.people],
                    doors=[d.__dict__ for d in kept.doors])
        taken += [outline for _, outline in base.blocks[1:]] + [
            rectangle(c, 2 * r, 2 * r, 0.0) for _, c, r in base.circles + base.legs()]
    elif furniture == "random":
        column_config = base.config.column
        entries, outlines = furnish(size[0], size[1], np.random.default_rng([seed, 25]),
                                    (column_config.size, column_config.from_north, column_config.from_east))
        data.update(entries)
        taken += outlines
    poses = random_car_poses(size[0], size[1], cars, np.random.default_rng(seed), taken=taken)
    if len(poses) < cars:
        raise UserError(f"scene {room!r}: no room for {cars} cars (placed {len(poses)})")
    data["cars"] = [{"name": f"c{i}", "pose": pose} for i, pose in enumerate(poses)]
    return Scene.from_dict(data, source=f"swarm({room}, {cars} cars, seed {seed}, furniture {furniture})")
