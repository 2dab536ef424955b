"""The swarm as Foxglove draws it: decoded telemetry in, Foxglove's own messages out (laptop side only).

    scene = SwarmScene()
    for topic, message in scene.update("car1", "pose", decoded, time_ns):   # (channel, foxglove message)
        ...

Everything is in the room frame (carbot.perception.room: origin the column's
centre, x east, y north), so one 3D panel with the display frame "room"
shows the whole swarm:

    /tf      foxglove.FrameTransform  room → <car> with every pose it knows; <car> → <car>/lidar
    /lidar   foxglove.PointCloud      every revolution of every car, frame <car>/lidar, only real returns
    /swarm   foxglove.SceneUpdate     one entity per car: outline coloured by state, heading, name,
                                      its place, the formation as it sees it, its neighbours (ghosts pale)
    /room    foxglove.SceneUpdate     the walls where the cars see them, the column
    /log     foxglove.Log             every state change, "<car>: <state> (<reason>)", but for the
                                      scanning and planning a stepwise car passes through every scan

The scans' body-frame angles already include the lidar's mounting (the
driver turns them once), and the lidar sits at the car's centre: <car> →
<car>/lidar is the identity. Messages are stamped with their arrival time
(unix ns): the car's own clock is monotonic, which Foxglove cannot place.
The car's outline and the column's size are the lab's defaults
(PerceptionConfig): telemetry does not carry them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from foxglove import messages as fg

from carbot.perception import PerceptionConfig

FRAME = "room"
TOPICS = ("/tf", "/lidar", "/swarm", "/room", "/log")
_LAB = PerceptionConfig()
# The monitor page's colours (carbot/monitor/static/index.html), RGB 0..1: the same car looks the same in both.
STATE_COLOURS = {
    "moving": (0.10, 0.45, 0.85), "settling": (0.30, 0.60, 0.90), "planning": (0.55, 0.55, 0.55),
    "scanning": (0.55, 0.55, 0.55), "converged": (0.15, 0.65, 0.25), "holding": (0.90, 0.55, 0.10),
    "arming": (0.60, 0.40, 0.80), "starting": (0.60, 0.40, 0.80), "stopping": (0.80, 0.10, 0.10),
}
TRANSIENT = frozenset({"scanning", "planning"})  # neither logged nor coloured: the state before them is shown
_UNKNOWN = (0.3, 0.3, 0.3)
_LEVELS = {"holding": fg.LogLevel.Warning, "stopping": fg.LogLevel.Warning}
Out = list[tuple[str, Any]]


@dataclass
class _Car:
    state: str = ""
    reason: str = ""
    walls: dict[str, float] = field(default_factory=dict)  # the latest perception's, m from the lidar
    pose: dict | None = None                               # the latest pose message that knew where it is


class SwarmScene:
    """What each car said last, and the Foxglove messages each new message makes."""

    def __init__(self) -> None:
        self._cars: dict[str, _Car] = {}
        self._room: dict[str, float] = {}  # wall side -> its coordinate in the room frame (x or y)

    def update(self, car: str, topic: str, message: dict, time_ns: int) -> Out:
        """The messages to log for one decoded, valid telemetry message (none for most topics)."""
        entry = self._cars.setdefault(car, _Car())
        stamp = _stamp(time_ns)
        if topic == "scan":
            return [("/lidar", _cloud(message, f"{car}/lidar", stamp))]
        if topic == "perception":
            entry.walls = {w["side"]: w["distance"] for w in message["walls"]}
            return []
        if topic == "state":
            if message["state"] in TRANSIENT:  # a stepwise car passes through these on every scan
                return []
            entry.state, entry.reason = message["state"], message["reason"]
            text = f"{car}: {entry.state}" + (f" ({entry.reason})" if entry.reason else "")
            out: Out = [("/log", fg.Log(timestamp=stamp, level=_LEVELS.get(entry.state, fg.LogLevel.Info),
                                        message=text, name=car))]
            if entry.pose is not None:  # the outline's colour follows the state
                out.append(("/swarm", _car_update(car, entry, stamp)))
            return out
        if topic == "pose" and message["known"]:
            entry.pose = message
            out = [("/tf", _transform(FRAME, car, message["x"], message["y"], message["heading"], stamp)),
                   ("/tf", _transform(car, f"{car}/lidar", 0.0, 0.0, 0.0, stamp)),
                   ("/swarm", _car_update(car, entry, stamp))]
            if self._see_walls(entry):
                out.append(("/room", self._room_update(stamp)))
            return out
        return []

    def _see_walls(self, car: _Car) -> bool:
        """The room's walls where this car sees them (its pose and its perception's distances); True if moved."""
        pose = car.pose
        assert pose is not None
        wall = car.walls
        at = {"north": pose["y"] + wall.get("north", math.nan), "south": pose["y"] - wall.get("south", math.nan),
              "east": pose["x"] + wall.get("east", math.nan), "west": pose["x"] - wall.get("west", math.nan)}
        moved = False
        for side, value in at.items():
            if math.isfinite(value) and abs(self._room.get(side, math.inf) - value) > 0.01:
                self._room[side] = value
                moved = True
        return moved

    def _room_update(self, stamp: fg.Timestamp) -> fg.SceneUpdate:
        room = self._room
        # a wall not seen yet is drawn as far as the others reach, or 8 m
        west, east = room.get("west", -8.0), room.get("east", _LAB.column_from_east)
        south, north = room.get("south", -8.0), room.get("north", _LAB.column_from_north)
        ends = {"north": ((west, north), (east, north)), "south": ((west, south), (east, south)),
                "east": ((east, south), (east, north)), "west": ((west, south), (west, north))}
        points = [_point(*p) for side in room for p in ends[side]]
        size = _LAB.column_size
        return fg.SceneUpdate(entities=[fg.SceneEntity(
            timestamp=stamp, frame_id=FRAME, id="room", frame_locked=True,
            lines=[fg.LinePrimitive(type=fg.LinePrimitiveLineType.LineList, thickness=0.04, points=points,
                                    color=fg.Color(r=0.1, g=0.1, b=0.1, a=1.0))],
            cubes=[fg.CubePrimitive(pose=_pose(0.0, 0.0, 0.0, z=0.5), size=fg.Vector3(x=size, y=size, z=1.0),
                                    color=fg.Color(r=0.4, g=0.4, b=0.4, a=1.0))],
            texts=[fg.TextPrimitive(pose=_pose(0.0, 0.0, 0.0, z=1.1), billboard=True, font_size=12.0,
                                    scale_invariant=True, text="column", color=fg.Color(r=0, g=0, b=0, a=1))])])


def _car_update(name: str, car: _Car, stamp: fg.Timestamp) -> fg.SceneUpdate:
    pose = car.pose
    assert pose is not None
    r, g, b = STATE_COLOURS.get(car.state, _UNKNOWN)
    x, y, heading = pose["x"], pose["y"], pose["heading"]
    cubes = [fg.CubePrimitive(pose=_pose(x, y, heading, z=0.1), size=fg.Vector3(x=_LAB.car_length, y=_LAB.car_width,
                                                                                z=0.2),
                              color=fg.Color(r=r, g=g, b=b, a=0.9))]
    for n in pose["neighbours"]:  # where this car believes the others are: ghosts and memories paler
        alpha = {"seen": 0.5, "remembered": 0.3}.get(n["kind"], 0.15)
        cubes.append(fg.CubePrimitive(pose=_pose(n["x"], n["y"], 0.0, z=0.02),
                                      size=fg.Vector3(x=_LAB.car_width, y=_LAB.car_width, z=0.04),
                                      color=fg.Color(r=r, g=g, b=b, a=alpha)))
    spheres = [fg.SpherePrimitive(pose=_pose(px, py, 0.0, z=0.01), size=fg.Vector3(x=0.12, y=0.12, z=0.02),
                                  color=fg.Color(r=r, g=g, b=b, a=0.6)) for px, py in pose["places"][1:]]
    cylinders = []
    lines = []
    if pose["place"] is not None:  # its own place: a ring-like disc, and a line from the car to it
        px, py = pose["place"]
        cylinders.append(fg.CylinderPrimitive(pose=_pose(px, py, 0.0, z=0.01), size=fg.Vector3(x=0.3, y=0.3, z=0.02),
                                              bottom_scale=1.0, top_scale=1.0, color=fg.Color(r=r, g=g, b=b, a=0.8)))
        lines.append(fg.LinePrimitive(type=fg.LinePrimitiveLineType.LineStrip, thickness=0.02,
                                      points=[_point(x, y), _point(px, py)], color=fg.Color(r=r, g=g, b=b, a=0.8)))
    label = name + (f" · {car.state}" if car.state else "")
    return fg.SceneUpdate(entities=[fg.SceneEntity(
        timestamp=stamp, frame_id=FRAME, id=f"car/{name}", frame_locked=True, cubes=cubes, spheres=spheres,
        cylinders=cylinders, lines=lines,
        arrows=[fg.ArrowPrimitive(pose=_pose(x, y, heading, z=0.22), shaft_length=0.3, shaft_diameter=0.03,
                                  head_length=0.1, head_diameter=0.08, color=fg.Color(r=0, g=0, b=0, a=1))],
        texts=[fg.TextPrimitive(pose=_pose(x, y, 0.0, z=0.45), billboard=True, font_size=14.0, scale_invariant=True,
                                text=label, color=fg.Color(r=0, g=0, b=0, a=1))])])


def _cloud(scan: dict, frame: str, stamp: fg.Timestamp) -> fg.PointCloud:
    """A scan's real returns as points (x, y, z float32): no-returns (distance 0, non-finite) are left out,
    so nothing piles up at the lidar."""
    angle = np.asarray(scan["angle"], dtype=float)
    distance = np.asarray(scan["distance"], dtype=float)
    real = np.isfinite(angle) & np.isfinite(distance) & (distance > 0)
    xyz = np.zeros((int(real.sum()), 4), dtype="<f4")
    xyz[:, 0] = distance[real] * np.cos(angle[real])
    xyz[:, 1] = distance[real] * np.sin(angle[real])
    xyz[:, 3] = np.asarray(scan["quality"], dtype=float)[real]
    f32 = fg.PackedElementFieldNumericType.Float32
    return fg.PointCloud(timestamp=stamp, frame_id=frame, pose=_pose(0.0, 0.0, 0.0), point_stride=16,
                         fields=[fg.PackedElementField(name=n, offset=4 * i, type=f32)
                                 for i, n in enumerate(("x", "y", "z", "intensity"))],
                         data=xyz.tobytes())


def _transform(parent: str, child: str, x: float, y: float, yaw: float, stamp: fg.Timestamp) -> fg.FrameTransform:
    return fg.FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                             translation=fg.Vector3(x=x, y=y, z=0.0), rotation=_yaw(yaw))


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> fg.Pose:
    return fg.Pose(position=fg.Vector3(x=x, y=y, z=z), orientation=_yaw(yaw))


def _yaw(yaw: float) -> fg.Quaternion:
    return fg.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _point(x: float, y: float) -> fg.Point3:
    return fg.Point3(x=x, y=y, z=0.0)


def _stamp(time_ns: int) -> fg.Timestamp:
    sec, nsec = divmod(time_ns, 1_000_000_000)
    return fg.Timestamp(sec, nsec)
