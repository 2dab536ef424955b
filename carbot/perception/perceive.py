"""One scan -> heading, column, walls and neighbours: the pipeline.

prepare (valid returns, sorted) -> segment -> walls (room orientation) ->
column (which wall is north) -> heading -> cars (outline fits) -> global frame.
Every failure on the way is a status, never an exception.

Given a heading hint (the heading tracked over the last scans), a scan whose
column is hidden still gives an answer: the walls fix the heading up to a
quarter turn, the hint picks the quarter (`column_seen` is then False).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from carbot.angles import wrap
from carbot.kinematics.geometry import outlines
from carbot.perception.cars import find_cars
from carbot.perception.column import (
    Column,
    choose,
    column_by_corners,
    column_candidates,
    column_from_heading,
    open_corners,
)
from carbot.perception.config import PerceptionConfig
from carbot.perception.result import ColumnCandidate, Neighbour, Perception, Wall, failed
from carbot.perception.scan import prepare
from carbot.perception.segment import STEP_SIGMAS, Segments, segment, split
from carbot.perception.walls import Room, find_walls

_DEFAULT = PerceptionConfig()
# A door changes which line is a wall, not the room's orientation: the walls found with a door turn it by
# 0.2 degrees at most; a line of clutter taken for a wall with a door (the furnished square's seed 23) by 7.6.
DOOR_TURN = math.radians(0.5)
_SIDES = ("north", "west", "south", "east")  # counter-clockwise from north
COLUMN_OVERLAP = 0.05  # m: a car's outline reaching this far into the column (its inscribed circle) is none


def perceive(angle, distance, quality, config: PerceptionConfig | None = None,
             heading_hint: float | None = None, by_corners: bool = False, hint_trusted: bool = False) -> Perception:
    """Perceive one scan given in the body frame: angle (rad, CCW), distance (m), quality (0 = no return);
    `heading_hint` (rad, global frame): the heading known from the last scans, used only if the
    column is not seen; `hint_trusted`: that heading has not been contradicted since the column was
    last seen, so a scan with no return towards the column's place takes it too (`column_from_heading`);
    `by_corners`: without the column or a hint, north from the one corner the scan does not see empty
    (`column_by_corners`)."""
    config = config or _DEFAULT
    points = prepare(angle, distance, quality, config)
    if isinstance(points, str):
        return failed(points)
    n = len(points)
    segs = segment(points, config)
    room = find_walls(segs, config)
    found, column = _column(segs, room, config, heading_hint, by_corners, hint_trusted)
    if isinstance(column, str) or not column.seen:
        # An open door in the north or east wall: the room behind it, seen through, passes for the wall,
        # and no corner is the column's, or the heading tracked places the car wrong. Looked for only then
        # (it costs a tenth of a scan), and taken only where it tells the column (seen, or placed by a
        # wall with a door): a door in the south or west wall places nothing, and with those walls taken
        # too the furnished T formed slower (docs/results.md).
        opened = find_walls(segs, config, doors=True)
        if (opened is not None and opened.doors
                and (room is None or abs(opened.orientation - room.orientation) <= DOOR_TURN)):
            found_opened, column_opened = _column(segs, opened, config, heading_hint, by_corners, hint_trusted)
            if not isinstance(column_opened, str) and (column_opened.seen or any(
                    (door - column_opened.north) % 4 in (0, 3) for door in opened.doors)):  # north, east
                room, found, column = opened, found_opened, column_opened
    if room is None:
        return failed("no_walls", n)
    if isinstance(column, str):
        # For the tracker, which can tell north over scans: the corners that look like the column,
        # and which of the four ways north can be the scan cannot rule out.
        corners = open_corners(segs, room, config)
        headings = [wrap(np.pi / 2 - room.orientation - north * np.pi / 2) for north in range(4)]
        return replace(failed(column, n), candidates=tuple(_candidate(c, room) for c in found),
                       quarters=tuple((float(h), bool(o)) for h, o in zip(headings, corners)))

    # North is room direction `column.north`: body angle orientation + north * 90°.
    north = room.orientation + column.north * np.pi / 2
    heading = wrap(np.pi / 2 - north)
    # Body frame -> global frame is a rotation by the heading; room frame -> global by heading + orientation.
    centre = None
    if column.centre is not None:
        x, y = _rotation(heading + room.orientation) @ column.centre
        centre = (float(x), float(y))

    pieces, candidates = _car_candidates(segs, room, column, config)
    cars = find_cars(pieces, candidates, config)
    c, s = math.cos(heading), math.sin(heading)
    neighbours = []
    for car, inside in zip(cars, _inside(room, cars, config)):  # a handful: plain floats
        u, v = float(car.centre[0]), float(car.centre[1])
        x, y = c * u - s * v, s * u + c * v
        distance = math.hypot(x, y)
        if inside and distance <= config.neighbour_range and not _on_the_column(car, room, column, config):
            neighbours.append(Neighbour(x, y, distance, math.atan2(y, x), wrap(car.yaw + heading), car.points))
    counts = np.bincount(room.wall, minlength=4).tolist()  # four walls: plain numbers
    walls = tuple(Wall(_SIDES[(k - column.north) % 4], offset, counts[k])
                  for k, offset in enumerate(room.offsets.tolist()) if math.isfinite(offset))
    return Perception("ok", float(heading), centre, tuple(neighbours), walls, n, column_seen=column.seen,
                      column_exact=column.exact)


def _column(segs: Segments, room: Room | None, config: PerceptionConfig, heading_hint: float | None,
            by_corners: bool, hint_trusted: bool) -> tuple[list[Column], Column | str]:
    """The corners that may hold the column, and the column: the one chosen, else by the heading
    tracked or the corners seen empty (`perceive`); a status naming why not where none is."""
    if room is None:
        return [], "no_walls"
    found = column_candidates(segs, room, config)
    column = choose(found, segs, room, config, heading_hint)
    if isinstance(column, str) and heading_hint is not None:
        column = column_from_heading(segs, room, heading_hint, config, hint_trusted)
    elif column == "no_column" and by_corners:
        column = column_by_corners(segs, room, config)
    return found, column


def _candidate(column, room) -> ColumnCandidate:
    """A corner that could be the column's, in the global frame its being north would give."""
    heading = wrap(np.pi / 2 - room.orientation - column.north * np.pi / 2)
    rotation = _rotation(heading + room.orientation)  # a quarter turn: the axes' weights swap or stay
    offset = rotation @ column.offset
    weight = np.abs(rotation) @ column.weight
    return ColumnCandidate(float(heading), (float(offset[0]), float(offset[1])),
                           (float(weight[0]), float(weight[1])))


def _car_candidates(segs, room, column, config: PerceptionConfig):
    """Segments that could be a car: enough returns, compact, near enough, off the walls, not the column.

    A segment is first cut where it goes on or off a wall: a car a few decimetres in front of a wall
    far away is one segment with it (`segment.py`), and its returns are the ones off the wall.
    Returns the segments so cut, and the candidates' indices among them.
    """
    uv = room.to_room(segs.xy)
    sigma = segs.sigma
    # On a wall's line, or beyond it (a car is inside the room): a piece of wall between two objects.
    # In directions +u, +v, -u, -v; a wall not found (NaN) compares False. One row per direction, each
    # compared on its own: numpy is several times slower on an n x 4 array's short rows.
    u, v = uv.T
    limit = room.offsets[:, None] - 3 * sigma - 0.03
    on_wall = (u > limit[0]) | (v > limit[1]) | (-u > limit[2]) | (-v > limit[3])
    on_wall[column.members] = True  # the column's returns are no car either
    # Only at a step in depth: a box standing against the wall runs into it and stays whole.
    distance = segs.distance
    step = np.abs(np.concatenate([distance[1:], distance[:1]]) - distance) > STEP_SIGMAS * sigma
    segs = split(segs, (on_wall != np.concatenate([on_wall[1:], on_wall[:1]])) & step)
    wall_share = np.bincount(segs.label, weights=on_wall, minlength=len(segs.starts)) / segs.sizes
    span = np.hypot(*(segs.xy[segs.ends - 1] - segs.xy[segs.starts]).T)
    closest = np.minimum.reduceat(segs.distance, segs.starts)
    diagonal = np.hypot(config.car_length, config.car_width)
    keep = ((segs.sizes >= config.min_car_points) & (span <= diagonal + 0.2) & (wall_share < 0.5)
            & (closest <= config.neighbour_range + config.car_length))
    return segs, keep.nonzero()[0]


def _inside(room, cars, config: PerceptionConfig) -> np.ndarray:
    """Which cars' fitted outlines lie inside every wall found (a piece of wall fitted as a car crosses it)."""
    if not cars:
        return np.empty(0, dtype=bool)
    poses = np.array([(car.centre[0], car.centre[1], car.yaw) for car in cars])
    corners = outlines(poses, config.car_length, config.car_width)
    uv = room.to_room(corners.reshape(-1, 2)).reshape(len(cars), 4, 2)
    reach = np.concatenate([uv, -uv], axis=2)  # corners x directions 0..3 (+u, +v, -u, -v)
    limit = room.offsets + 3 * config.noise(np.hypot(uv[..., 0], uv[..., 1]))[..., None]
    return (~np.isfinite(room.offsets) | (reach <= limit)).all(axis=(1, 2))


def _on_the_column(car, room, column, config: PerceptionConfig) -> bool:
    """Whether the car's fitted outline reaches into the column (seen, or placed by the walls) by
    more than COLUMN_OVERLAP: the column's returns that its square leaves out, fitted as a car."""
    if column.centre is None:
        return False
    c, s = math.cos(room.orientation), math.sin(room.orientation)
    u, v = float(column.centre[0]), float(column.centre[1])
    dx, dy = c * u - s * v - float(car.centre[0]), s * u + c * v - float(car.centre[1])  # body frame
    cy, sy = math.cos(car.yaw), math.sin(car.yaw)
    along, across = abs(cy * dx + sy * dy) - config.car_length / 2, abs(cy * dy - sy * dx) - config.car_width / 2
    outline = math.hypot(max(along, 0.0), max(across, 0.0)) + min(max(along, across), 0.0)  # < 0 inside
    return outline < config.column_size / 2 - COLUMN_OVERLAP


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])
