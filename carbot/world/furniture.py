"""Furniture for a rectangular room, drawn from a seed: what a real lab has that the empty room has not.

`furnish(width, height, rng)` gives scene-file entries (boxes, posts,
chairs, people, doors) for a room whose reference column stands at its
default place (north-east): boxes and shelves along the walls, an object in
some of the other three corners (`corner_objects`: a round bin about 0.30 m
across, or a box near the column's size, at about the column's distance from
the walls: the look-alikes a heading could be taken from), chairs, a person
standing and one walking through, an open door. The column itself and the
space around it are kept clear, and no two objects overlap. Outlines taken
are returned too, so that the cars' starts can be drawn clear of them.

A box exactly the column's size exactly where the column would stand in
another corner is not drawn: that room has two columns, and no car could
tell north in it.
"""

from __future__ import annotations

import numpy as np

from carbot.kinematics.geometry import contains, convex_overlap, rectangle

COLUMN_CLEAR = 0.9       # m around the column's centre kept free: the column must stay the column
CORNER_DISTANCE = (0.30, 0.75)  # m from each wall: the centre of a corner object
BIN_RADIUS = (0.13, 0.17)
LOOK_ALIKE = (0.22, 0.40)       # m: a corner box's side
TWIN_MARGIN = (0.05, 0.08)      # a corner box closer than this to the column's size and both distances: a twin
GAP = 0.05               # m between two objects


def furnish(width: float, height: float, rng: np.random.Generator,
            column: tuple[float, float, float] = (0.30, 0.50, 0.50)) -> tuple[dict, list[np.ndarray]]:
    """Random furniture for a width x height room, the column (size, from_north, from_east) at its
    default place. Returns the scene entries and the outlines they take (for placing cars)."""
    room = _Room(width, height, (width - column[2], height - column[1]))
    entries: dict[str, list] = {"boxes": [], "posts": [], "chairs": [], "people": [], "doors": []}
    if rng.random() < 0.5:
        entries["doors"].append(_door(width, height, rng))
    for _ in range(rng.integers(1, 4)):  # boxes and shelves along the walls
        box = _along_a_wall(width, height, rng)
        if room.put(rectangle(box["centre"], *box["size"], box["yaw"])):
            entries["boxes"].append(box)
    entries_corner = corner_objects(width, height, rng, column, chance=0.7)
    for kind, entry, outline in entries_corner:
        if room.put(outline):
            entries[kind].append(entry)
    for _ in range(rng.integers(0, 3)):  # chairs: four legs, 0.40 m apart
        chair = {"centre": _anywhere(width, height, rng, 0.3), "yaw": float(rng.uniform(-np.pi, np.pi)),
                 "leg": str(rng.choice(["round", "square"]))}
        if room.put(rectangle(chair["centre"], 0.43, 0.43, chair["yaw"])):
            entries["chairs"].append(chair)
    if rng.random() < 0.5:  # a person standing
        person = {"path": [_anywhere(width, height, rng, 0.5)]}
        if room.put(rectangle(person["path"][0], 0.4, 0.4, 0.0)):
            entries["people"].append(person)
    if rng.random() < 0.5:  # a person walking through, to and fro; they wait for a car in the way
        path = [_anywhere(width, height, rng, 0.6), _anywhere(width, height, rng, 0.6)]
        # Where they start is taken: the cars start clear of it (a car drawn there overlapped them).
        if np.hypot(*np.subtract(path[1], path[0])) > 1.5 and room.put(rectangle(path[0], 0.4, 0.4, 0.0)):
            entries["people"].append({"path": path, "speed": float(rng.uniform(0.3, 0.8))})
    return entries, room.taken


def corner_objects(width: float, height: float, rng: np.random.Generator,
                   column: tuple[float, float, float] = (0.30, 0.50, 0.50), chance: float = 0.7) -> list:
    """Objects in the three corners without the column, each with probability `chance`: a round bin, or
    a box near the column's size, its centre about the column's distance from both walls. Returns
    (scene key, entry, outline) triples, not yet checked against anything else."""
    out = []
    for corner in ((0.0, 0.0), (width, 0.0), (0.0, height)):
        if rng.random() >= chance:
            continue
        inward = np.sign(np.array([width / 2, height / 2]) - corner)
        offsets = rng.uniform(*CORNER_DISTANCE, size=2)
        centre = [float(v) for v in np.asarray(corner) + inward * offsets]
        if rng.random() < 0.5:
            radius = float(rng.uniform(*BIN_RADIUS))
            out.append(("posts", {"centre": centre, "radius": radius}, rectangle(centre, 2 * radius, 2 * radius, 0.0)))
            continue
        side = float(rng.uniform(*LOOK_ALIKE))
        # The column's distances seen from this corner (north and east turned with it) are either way round.
        if abs(side - column[0]) < TWIN_MARGIN[0] and all(abs(o - column[1]) < TWIN_MARGIN[1] for o in offsets):
            side = column[0] + np.sign(side - column[0] or 1.0) * TWIN_MARGIN[0]
        yaw = 0.0 if rng.random() < 0.7 else float(rng.uniform(-0.3, 0.3))
        other = side if rng.random() < 0.6 else float(rng.uniform(*LOOK_ALIKE))
        out.append(("boxes", {"centre": centre, "size": [side, other], "yaw": yaw},
                    rectangle(centre, side, other, yaw)))
    return out


def _door(width: float, height: float, rng: np.random.Generator) -> dict:
    wall = str(rng.choice(["north", "east", "south", "west"]))
    length = width if wall in ("north", "south") else height
    door_width = float(rng.uniform(0.8, 1.0))
    # Not in the column's corner: the column stands 0.5 m from the north and east walls.
    lo, hi = 0.3 + door_width / 2, length - 0.3 - door_width / 2 - (1.2 if wall in ("north", "east") else 0.0)
    return {"wall": wall, "at": float(rng.uniform(lo, hi)), "width": door_width,
            "depth": float(rng.uniform(1.0, 3.0))}


def _along_a_wall(width: float, height: float, rng: np.random.Generator) -> dict:
    """A box or shelf standing along a wall, a few centimetres off it at most."""
    length, depth = float(rng.uniform(0.6, 1.8)), float(rng.uniform(0.25, 0.5))
    gap = float(rng.uniform(0.0, 0.05)) + 0.01
    wall = int(rng.integers(4))
    span = width if wall in (0, 2) else height
    at = float(rng.uniform(length / 2 + 0.05, max(span - length / 2 - 0.05, length / 2 + 0.05)))
    off = gap + depth / 2
    centre = [(at, off), (width - off, at), (at, height - off), (off, at)][wall]
    return {"centre": [float(centre[0]), float(centre[1])], "size": [length, depth],
            "yaw": 0.0 if wall in (0, 2) else float(np.pi / 2)}


def _anywhere(width: float, height: float, rng: np.random.Generator, margin: float) -> list[float]:
    return [float(rng.uniform(margin, width - margin)), float(rng.uniform(margin, height - margin))]


class _Room:
    """Outlines placed so far, clear of each other, of the walls and of the column's surroundings."""

    def __init__(self, width: float, height: float, column: tuple[float, float]):
        self.outline = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
        self.column = np.asarray(column)
        self.taken: list[np.ndarray] = []

    def put(self, outline: np.ndarray) -> bool:
        if not contains(self.outline, outline).all():
            return False
        if np.hypot(*(outline - self.column).T).min() < COLUMN_CLEAR:
            return False
        centre = outline.mean(axis=0)
        grown = outline + (outline - centre) / np.hypot(*(outline - centre).T)[:, None] * GAP
        if any(convex_overlap(grown, other) for other in self.taken):
            return False
        self.taken.append(outline)
        return True
