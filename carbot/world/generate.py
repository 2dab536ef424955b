"""Random scenes from a seed, for evaluating perception on many rooms.

`random_scene(seed)` gives a rectangular room (4 x 4 m to 10 x 8 m) with the
reference column at its default place in the north-east corner, the sensing
car "me" anywhere and facing anywhere, 1-7 other cars at random poses, and
random clutter: boxes whose sides are unlike a car's, chairs (four thin legs),
people (two legs) and thin posts.

Placement keeps a clearance around every car (`CAR_CLEARANCE`): cars in a
formation keep their distance, and a car flush against a wall is one surface
with it for a 1°-resolution lidar. Clutter may stand anywhere else, also in
front of the column or of a car.
"""

from __future__ import annotations

import numpy as np

from carbot.kinematics.geometry import contains, convex_overlap, rectangle
from carbot.world.furniture import corner_objects
from carbot.world.scene import Scene

SENSING_CAR = "me"
CAR_CLEARANCE = 0.20  # m kept free around every car
CLUTTER_CLEARANCE = 0.05  # m between two pieces of clutter
CAR_LENGTH, CAR_WIDTH = 0.45, 0.30
_CAR_LIKE = (CAR_WIDTH, CAR_LENGTH)
_UNLIKE_MARGIN = 0.10  # a box side is at least this far from both car dimensions
_ATTEMPTS = 200  # placements tried per object before leaving it out


def random_scene(seed: int, corners: bool = False) -> Scene:
    """A random room with cars and clutter; the sensing car is named `SENSING_CAR`. `corners`: also
    furniture in the corners without the column (`furniture.corner_objects`: round bins, boxes near
    the column's size, about where the column would stand), drawn after the rest, so that the rest
    of the scene is the same as without."""
    rng = np.random.default_rng(seed)
    width, height = rng.uniform(4.0, 10.0), rng.uniform(4.0, 8.0)
    placer = _Placer(width, height)
    placer.taken.append(rectangle((width - 0.5, height - 0.5), 0.30, 0.30, 0.0))  # the column, default place

    cars = []
    for name in [SENSING_CAR] + [f"car{i}" for i in range(rng.integers(1, 8))]:
        pose = placer.place_car(rng)
        if pose is not None:
            cars.append({"name": name, "pose": pose})

    boxes, posts, chairs = [], [], []
    for _ in range(rng.integers(0, 4)):
        size = [_unlike_car_side(rng), _unlike_car_side(rng)]
        spot = placer.place(rng, lambda c, yaw, size=size: rectangle(c, size[0], size[1], yaw))
        if spot is not None:
            boxes.append({"centre": spot[0], "size": size, "yaw": spot[1]})
    for _ in range(rng.integers(0, 3)):  # chairs: four legs, 0.40 m apart
        leg = str(rng.choice(["round", "square"]))
        spot = placer.place(rng, lambda c, yaw: rectangle(c, 0.43, 0.43, yaw))
        if spot is not None:
            chairs.append({"centre": spot[0], "yaw": spot[1], "leg": leg})
    for _ in range(rng.integers(0, 3)):  # people: two legs, 6-8 cm radius, feet apart
        radius, apart = rng.uniform(0.06, 0.08), rng.uniform(0.20, 0.40)
        spot = placer.place(rng, lambda c, yaw, apart=apart, radius=radius:
                            rectangle(c, apart + 2 * radius, 2 * radius, yaw))
        if spot is not None:
            (x, y), yaw = spot
            offset = np.array([np.cos(yaw), np.sin(yaw)]) * apart / 2
            posts += [{"centre": [x + dx, y + dy], "radius": radius} for dx, dy in (offset, -offset)]
    for _ in range(rng.integers(0, 3)):  # thin posts: table legs, poles
        radius = rng.uniform(0.01, 0.05)
        spot = placer.place(rng, lambda c, yaw, radius=radius: rectangle(c, 2 * radius, 2 * radius, 0.0))
        if spot is not None:
            posts.append({"centre": spot[0], "radius": radius})

    if corners:
        for kind, entry, outline in corner_objects(width, height, rng):
            if placer.put(outline):
                (boxes if kind == "boxes" else posts).append(entry)
    return Scene.from_dict({"room": {"size": [width, height]}, "cars": cars, "boxes": boxes,
                            "posts": posts, "chairs": chairs}, source=f"random_scene({seed})")


def random_car_poses(width: float, height: float, count: int, rng: np.random.Generator,
                     taken: list[np.ndarray] | None = None) -> list[list[float]]:
    """`count` random car poses [x, y, yaw] in a width x height room, clear of the `taken` outlines
    and of each other by CAR_CLEARANCE; fewer where no room is left for one."""
    placer = _Placer(width, height)
    placer.taken.extend(taken or [])
    poses = (placer.place_car(rng) for _ in range(count))
    return [pose for pose in poses if pose is not None]


def _unlike_car_side(rng: np.random.Generator) -> float:
    while True:
        side = rng.uniform(0.15, 1.2)
        if min(abs(side - s) for s in _CAR_LIKE) >= _UNLIKE_MARGIN:
            return float(side)


class _Placer:
    """Rejection sampling of outlines inside the room, clear of everything placed so far."""

    def __init__(self, width: float, height: float):
        self.room = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
        self.taken: list[np.ndarray] = []
        self.cars: list[np.ndarray] = []

    def place_car(self, rng: np.random.Generator) -> list[float] | None:
        pad = 2 * CAR_CLEARANCE
        spot = self.place(rng, lambda c, yaw: rectangle(c, CAR_LENGTH + pad, CAR_WIDTH + pad, yaw), car=True)
        return None if spot is None else [spot[0][0], spot[0][1], spot[1]]

    def put(self, shape: np.ndarray) -> bool:
        """Place this outline if it is inside the room and clear of the others."""
        if not contains(self.room, shape).all():
            return False
        if any(convex_overlap(_grown(shape, shape.mean(axis=0), CLUTTER_CLEARANCE), o) for o in self.taken):
            return False
        self.taken.append(shape)
        return True

    def place(self, rng: np.random.Generator, outline, car: bool = False):
        """A random (centre, yaw) whose outline is inside the room and clear of the others, or None."""
        w, h = self.room[2]
        for _ in range(_ATTEMPTS):
            centre = [float(rng.uniform(0.0, w)), float(rng.uniform(0.0, h))]
            yaw = float(rng.uniform(-np.pi, np.pi))
            shape = outline(centre, yaw)
            if not contains(self.room, shape).all():
                continue
            # Clutter keeps the cars' clearance too: the cars were placed with it padded in.
            grown = shape if car else _grown(shape, centre, CLUTTER_CLEARANCE)
            if any(convex_overlap(grown, other) for other in self.taken):
                continue
            self.taken.append(shape)
            return centre, yaw
        return None


def _grown(shape: np.ndarray, centre: list[float], by: float) -> np.ndarray:
    """A convex outline pushed outwards by about `by` (corners moved away from the centre)."""
    offsets = shape - np.asarray(centre)
    lengths = np.hypot(offsets[:, 0], offsets[:, 1])[:, None]
    return shape + offsets / lengths * by * np.sqrt(2)
