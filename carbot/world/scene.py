"""The simulated room: walls, the reference column, cars and clutter, from a YAML scene file.

The file is validated like every carbot config (`carbot.config`): unknown
keys, wrong types and bad ranges are a `ConfigError` naming the file and the
key path; so are placements that cannot be (a car outside the room, two cars
overlapping, two cars with one name).

Every object is assumed taller than the lidar's scan plane. Cars move
(`Scene.set_pose`); everything else stays where the file put it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from carbot.config import ConfigError, load, read_yaml, setting
from carbot.kinematics.geometry import (
    Pose,
    contains,
    convex_overlap,
    edges,
    is_simple,
    point_segment_distances,
    rectangle,
    signed_area,
)
from carbot.shipped import is_path, scene_path
from carbot.world.raycast import Obstacles


@dataclass(frozen=True)
class RoomConfig:
    size: tuple[float, float] | None = setting(
        None, doc="a rectangular room: east-west and north-south size (m), south-west corner at (0, 0)")
    polygon: list[tuple[float, float]] | None = setting(
        None, doc="any simple polygon of walls instead: its corners (m), in order")

    def __post_init__(self) -> None:
        if (self.size is None) == (self.polygon is None):
            raise ValueError("give exactly one of size or polygon")
        if self.size is not None and min(self.size) <= 0:
            raise ValueError(f"size must be positive, got {list(self.size)}")
        if self.polygon is not None and not is_simple(np.array(self.polygon)):
            raise ValueError("polygon must have at least 3 corners and no crossing or touching sides")

    def corners(self) -> np.ndarray:
        """The walls' corners, counter-clockwise."""
        if self.size is not None:
            w, h = self.size
            return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
        corners = np.array(self.polygon, dtype=float)
        return corners if signed_area(corners) > 0 else corners[::-1]


@dataclass(frozen=True)
class ColumnConfig:
    size: float = setting(0.30, above=0.0, doc="side of the square reference column (m)")
    from_north: float = setting(0.50, minimum=0.0, doc="its centre's distance from the north wall (m)")
    from_east: float = setting(0.50, minimum=0.0, doc="its centre's distance from the east wall (m)")
    centre: tuple[float, float] | None = setting(
        None, doc="its centre (m) instead; the north and east walls are the room's northmost and eastmost")
    yaw: float = setting(0.0, doc="its rotation (rad); 0 puts its sides along the walls of a rectangular room")


@dataclass(frozen=True)
class CarConfig:
    name: str = setting(doc="the car's name, unique in the scene")
    pose: tuple[float, float, float] = setting(doc="x (m, east), y (m, north), yaw (rad, CCW from east)")
    length: float = setting(0.45, above=0.0, doc="outline along the car's forward axis (m); the lidar is at its centre")
    width: float = setting(0.30, above=0.0, doc="outline across the car (m)")


@dataclass(frozen=True)
class BoxConfig:
    centre: tuple[float, float] = setting(doc="centre (m)")
    size: tuple[float, float] = setting(doc="length along yaw and width (m)")
    yaw: float = setting(0.0, doc="rotation (rad)")

    def __post_init__(self) -> None:
        if min(self.size) <= 0:
            raise ValueError(f"size must be positive, got {list(self.size)}")


@dataclass(frozen=True)
class PostConfig:
    centre: tuple[float, float] = setting(doc="centre (m)")
    radius: float = setting(above=0.0, doc="radius (m)")


@dataclass(frozen=True)
class ChairConfig:
    centre: tuple[float, float] = setting(doc="centre of the four legs (m)")
    yaw: float = setting(0.0, doc="rotation (rad)")
    spacing: tuple[float, float] = setting((0.40, 0.40), doc="distance between leg centres, along and across yaw (m)")
    leg: Literal["round", "square"] = setting("round", doc="shape of the legs")
    leg_size: float = setting(0.03, above=0.0, doc="diameter or side of a leg (m)")

    def __post_init__(self) -> None:
        if min(self.spacing) <= self.leg_size:
            raise ValueError(f"spacing {list(self.spacing)} must exceed leg_size {self.leg_size}")

    def leg_centres(self) -> np.ndarray:
        return rectangle(self.centre, self.spacing[0], self.spacing[1], self.yaw)


@dataclass(frozen=True)
class PersonConfig:
    path: list[tuple[float, float]] = setting(doc="where the person stands (one point) or walks to and fro "
                                                  "(two or more points, m)")
    speed: float = setting(0.0, minimum=0.0, doc="walking speed (m/s); 0 stands at the path's first point")
    leg_radius: float = setting(0.07, above=0.0, doc="radius of a leg (m)")
    apart: float = setting(0.25, above=0.0, doc="distance between the legs' centres, across the way (m)")

    def __post_init__(self) -> None:
        if not self.path:
            raise ValueError("path must have at least one point")


@dataclass(frozen=True)
class DoorConfig:
    wall: Literal["north", "east", "south", "west"] = setting(doc="the wall of a rectangular room it is in")
    at: float = setting(doc="its centre along the wall: x for north/south, y for east/west (m)")
    width: float = setting(0.9, above=0.0, doc="the opening (m)")
    depth: float = setting(1.5, above=0.0, doc="how far beyond it the corridor's far wall stands (m)")


@dataclass(frozen=True)
class SceneConfig:
    room: RoomConfig = setting(doc="the walls")
    column: ColumnConfig = setting(default_factory=ColumnConfig, doc="the reference column")
    cars: list[CarConfig] = setting(default_factory=list, doc="the cars and their start poses")
    boxes: list[BoxConfig] = setting(default_factory=list, doc="clutter: boxes (oriented rectangles)")
    posts: list[PostConfig] = setting(default_factory=list, doc="clutter: round posts, bins, single legs")
    chairs: list[ChairConfig] = setting(default_factory=list, doc="clutter: chairs, seen as their four legs")
    people: list[PersonConfig] = setting(default_factory=list, doc="people: two legs, standing or walking")
    doors: list[DoorConfig] = setting(default_factory=list, doc="open doors: gaps in the walls of a rectangular "
                                                                "room, a corridor's wall beyond")


@dataclass(frozen=True)
class Car:
    """A car's fixed outline; its pose lives in the Scene, because it moves."""

    name: str
    length: float
    width: float


class Scene:
    """The room at one moment: static geometry plus the cars' current poses."""

    def __init__(self, config: SceneConfig, source: str = "<scene>"):
        self.config = config
        self.room = config.room.corners()
        self.column_centre, self.column = _column(config.column, self.room, source)
        self.cars = {c.name: Car(c.name, c.length, c.width) for c in config.cars}
        self._poses = {c.name: Pose(*c.pose) for c in config.cars}
        square_legs, round_legs = _chair_legs(config.chairs)
        self._blocks = [("column", self.column)] + [
            (f"boxes[{i}]", rectangle(b.centre, b.size[0], b.size[1], b.yaw)) for i, b in enumerate(config.boxes)
        ] + square_legs
        self._circles = [(f"posts[{i}]", np.array(p.centre, dtype=float), p.radius)
                         for i, p in enumerate(config.posts)] + round_legs
        self._walked = [0.0] * len(config.people)  # m each person has walked along their path
        self._check_placement(source)
        self._walls, self._corridors = _walls(self.room, config.doors, source)
        self._static = self._static_obstacles()

    @classmethod
    def from_dict(cls, data: object, source: str = "<scene>") -> Scene:
        return cls(load(SceneConfig, data, source=source), source)

    @property
    def walls(self) -> tuple[np.ndarray, np.ndarray]:
        """The walls as (starts, vectors): the room's sides with the doors cut out, and the corridors'."""
        return self._walls

    def on_the_floor(self, points: np.ndarray) -> np.ndarray:
        """Which points (k x 2) are inside the room, or in a corridor behind one of its open doors."""
        inside = contains(self.room, points)
        for corridor in self._corridors:
            inside |= contains(corridor, points)
        return inside

    @property
    def car_names(self) -> list[str]:
        return list(self.cars)

    def pose(self, name: str) -> Pose:
        return self._poses[self._known(name)]

    def set_pose(self, name: str, pose: tuple[float, float, float]) -> None:
        """Move a car; the next scan sees it there. No collision check: the simulation decides."""
        self._poses[self._known(name)] = Pose(*(float(v) for v in pose))

    def outline(self, name: str) -> np.ndarray:
        """The car's 4 corners (global frame, counter-clockwise)."""
        car, pose = self.cars[self._known(name)], self._poses[name]
        return rectangle((pose.x, pose.y), car.length, car.width, pose.yaw)

    def add_box(self, centre: tuple[float, float], size: tuple[float, float], yaw: float = 0.0) -> str:
        """Set a box down in the room now (somebody puts one there); the next scan sees it. Returns
        its key, numbered on from the scene file's boxes. Not checked against the cars, and not known
        to a HilWorld's contact record, which takes the fixed objects at its start."""
        box = BoxConfig(centre=tuple(centre), size=tuple(size), yaw=yaw)
        key = f"boxes[{sum(k.startswith('boxes[') for k, _ in self._blocks)}]"
        corners = rectangle(box.centre, box.size[0], box.size[1], box.yaw)
        if not contains(self.room, corners).all():
            raise ValueError(f"{key} at {list(box.centre)} is not inside the room")
        self._blocks.append((key, corners))
        self._static = self._static_obstacles()
        return key

    @property
    def blocks(self) -> list[tuple[str, np.ndarray]]:
        """The fixed convex solids (column, boxes, square chair legs) as (scene-file key, corners)."""
        return list(self._blocks)

    @property
    def circles(self) -> list[tuple[str, np.ndarray, float]]:
        """The fixed round solids (posts, round chair legs) as (scene-file key, centre, radius)."""
        return list(self._circles)

    def legs(self) -> list[tuple[str, np.ndarray, float]]:
        """The people's legs where they are now, as (scene-file key, centre, radius): they move."""
        out = []
        for i, (person, walked) in enumerate(zip(self.config.people, self._walked)):
            centre, direction = _along(np.array(person.path, dtype=float), walked)
            across = np.array([-direction[1], direction[0]]) * person.apart / 2
            out += [(f"people[{i}]", centre + across, person.leg_radius),
                    (f"people[{i}]", centre - across, person.leg_radius)]
        return out

    def walk(self, dt: float, keep_off: float = 0.3) -> None:
        """The walking people go on for `dt` s, each unless a leg would come within `keep_off` (m) of
        a car: a person waits for a car in the way, as people do, rather than walk into it."""
        outlines = [self.outline(n) for n in self.cars]
        for i, person in enumerate(self.config.people):
            if person.speed <= 0 or len(person.path) < 2:
                continue
            before = self._walked[i]
            self._walked[i] = before + person.speed * dt
            mine = [(c, r) for key, c, r in self.legs() if key == f"people[{i}]"]
            if any(_circle_near(c, r + keep_off, outline) for outline in outlines for c, r in mine):
                self._walked[i] = before

    def obstacles(self, exclude: str | None = None) -> Obstacles:
        """Everything a ray can hit now, without the car named `exclude` (the sensing car's own body)."""
        others = [self.outline(n) for n in self.cars if n != exclude]
        legs = self.legs()
        if not others and not legs:
            return self._static
        starts, vectors = zip(*(edges(o) for o in others)) if others else ((np.empty((0, 2)),), (np.empty((0, 2)),))
        centres = np.array([c for _, c, _ in legs], dtype=float).reshape(-1, 2)
        radii = np.array([r for _, _, r in legs], dtype=float)
        return self._static + Obstacles(np.vstack(starts), np.vstack(vectors), centres, radii)

    def _known(self, name: str) -> str:
        if name not in self.cars:
            raise KeyError(f"no car named {name!r} in the scene (cars: {', '.join(self.cars) or 'none'})")
        return name

    def _static_obstacles(self) -> Obstacles:
        parts = [self._walls] + [edges(block) for _, block in self._blocks]
        starts, vectors = zip(*parts)
        centres = np.array([c for _, c, _ in self._circles], dtype=float).reshape(-1, 2)
        radii = np.array([r for _, _, r in self._circles], dtype=float)
        return Obstacles(np.vstack(starts), np.vstack(vectors), centres, radii)

    def _check_placement(self, source: str) -> None:
        for key, block in self._blocks[1:]:
            if not contains(self.room, block).all():
                raise ConfigError(source, key, "not inside the room")
        for key, centre, radius in self._circles:
            if not contains(self.room, rectangle(centre, 2 * radius, 2 * radius, 0.0)).all():
                raise ConfigError(source, key, "not inside the room")
        # A circle counts as its bounding square here: a little strict, never lenient.
        solids = self._blocks + [(key, rectangle(c, 2 * r, 2 * r, 0.0)) for key, c, r in self._circles + self.legs()]
        placed: list[tuple[str, np.ndarray]] = []
        for i, car in enumerate(self.config.cars):
            key = f"cars[{i}]"
            if car.name in (name for name, _ in placed):
                raise ConfigError(source, f"{key}.name", f"a second car named {car.name!r}")
            outline = self.outline(car.name)
            if not contains(self.room, outline).all():
                raise ConfigError(source, f"{key}.pose", f"car {car.name!r} is not inside the room")
            for other_key, other in solids + [(f"car {n!r}", o) for n, o in placed]:
                if convex_overlap(outline, other):
                    raise ConfigError(source, f"{key}.pose", f"car {car.name!r} overlaps {other_key}")
            placed.append((car.name, outline))


def _column(config: ColumnConfig, room: np.ndarray, source: str) -> tuple[np.ndarray, np.ndarray]:
    if config.centre is not None:
        centre = np.array(config.centre, dtype=float)
    else:
        centre = np.array([room[:, 0].max() - config.from_east, room[:, 1].max() - config.from_north])
    corners = rectangle(centre, config.size, config.size, config.yaw)
    if not contains(room, corners).all():
        raise ConfigError(source, "column", f"the column at {centre.round(3).tolist()} is not inside the room")
    return centre, corners


def _walls(room: np.ndarray, doors: list[DoorConfig],
           source: str) -> tuple[tuple[np.ndarray, np.ndarray], list[np.ndarray]]:
    """The walls as (starts, vectors): the room's sides, each door cut out of its wall and a corridor
    behind it (its far wall `depth` beyond, running a metre past the door each way, and its ends);
    and the corridors' outlines."""
    starts, vectors = edges(room)
    if not doors:
        return (starts, vectors), []
    if len(room) != 4 or not np.allclose(room[0], 0.0):
        raise ConfigError(source, "doors", "doors need a rectangular room (room.size)")
    w, h = room[2]
    # Each wall: a point on it, the direction along it, the outward normal, its length.
    frames = {"south": ((0, 0), (1, 0), (0, -1), w), "east": ((w, 0), (0, 1), (1, 0), h),
              "north": ((0, h), (1, 0), (0, 1), w), "west": ((0, 0), (0, 1), (-1, 0), h)}
    cuts: dict[str, list[tuple[float, float]]] = {side: [] for side in frames}
    extra, corridors = [], []
    for i, door in enumerate(doors):
        origin, along, out, length = (np.array(v, dtype=float) if k < 3 else v
                                      for k, v in enumerate(frames[door.wall]))
        lo, hi = door.at - door.width / 2, door.at + door.width / 2
        if lo < 0.05 or hi > length - 0.05:
            raise ConfigError(source, f"doors[{i}]", "the door does not fit in its wall")
        cuts[door.wall].append((lo, hi))
        a, b = origin + along * (lo - 1.0), origin + along * (hi + 1.0)
        back = out * door.depth
        extra += [(a + back, b - a), (a, back), (b, back)]
        corridors.append(np.array([a, b, b + back, a + back]))
    segments = []
    for side, (origin, along, _, length) in frames.items():
        origin, along = np.array(origin, dtype=float), np.array(along, dtype=float)
        at = 0.0
        for lo, hi in sorted(cuts[side]) + [(length, length)]:
            if lo > at:
                segments.append((origin + along * at, along * (lo - at)))
            at = max(at, hi)
    segments += extra
    return (np.array([s for s, _ in segments]), np.array([v for _, v in segments])), corridors


def _along(path: np.ndarray, walked: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a person is who has walked `walked` m to and fro along `path`, and which way they face."""
    if len(path) < 2:
        return path[0], np.array([1.0, 0.0])
    legs = np.diff(path, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    total = float(lengths.sum())
    at = walked % (2 * total) if total > 0 else 0.0
    backwards = at > total
    if backwards:
        at = 2 * total - at
    k = min(int(np.searchsorted(np.cumsum(lengths), at)), len(legs) - 1)
    start = float(np.cumsum(lengths)[k] - lengths[k])
    direction = legs[k] / max(lengths[k], 1e-9)
    return path[k] + direction * (at - start), -direction if backwards else direction


def _circle_near(centre: np.ndarray, reach: float, polygon: np.ndarray) -> bool:
    starts, vectors = edges(polygon)
    return bool(contains(polygon, centre[None])[0] or point_segment_distances(centre, starts, vectors).min() < reach)


def _chair_legs(chairs: list[ChairConfig]) -> tuple[list, list]:
    """Chair legs as (key, square corners) blocks and (key, centre, radius) circles."""
    squares, circles = [], []
    for i, chair in enumerate(chairs):
        for centre in chair.leg_centres():
            if chair.leg == "square":
                squares.append((f"chairs[{i}]", rectangle(centre, chair.leg_size, chair.leg_size, chair.yaw)))
            else:
                circles.append((f"chairs[{i}]", centre, chair.leg_size / 2))
    return squares, circles


def load_scene(path: str | Path) -> Scene:
    """A scene from a YAML file: a shipped scene's name (`lab6x5`) or a file's path (carbot.shipped)."""
    path = Path(path) if is_path(path) else scene_path(str(path))
    data = read_yaml(path)
    return Scene.from_dict({} if data is None else data, source=str(path))
