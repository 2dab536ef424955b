"""What a car believes across scans about the things it sees: furniture stands still, cars move in.

The walls and the column fix the car's position in the room, not only its
heading, so every scan can be laid down in one room frame (origin: the
column's centre, axes: the global frame's), the same for every car and for
every scan. `RoomMap` keeps, for each 5 cm cell of that frame, when a ray
last passed through it (the scan saw it empty). That tells the things
perception fits a car's outline to apart:

- a car stands where the room was seen empty before: it moved there (a
  formation's places are almost never where the cars start), and the
  returns it was fitted to lie where rays passed before; furniture's
  surface no ray has ever passed through;
- a ray through the fitted centre now (between a chair's legs, a person's)
  says no car's body is there;
- where no ray has ever passed, a car that has not moved yet and a piece of
  furniture (a box, a bin: its fit's centre is inside it) look alike. Those
  are "unconfirmed": kept while the cars that moved in are fewer than the
  formation's others (N - 1), the ones seen in the most scans first; once
  N - 1 cars are confirmed in one scan, the rest are furniture, and left
  out, where they stand, for good (a car hidden later does not leave its
  slot to a bin that passes for a car); so is whatever stood unmoved
  elsewhere before, and a thing fitted up to FITTED_SPREAD off furniture
  that has not moved in is that furniture seen from another side;
- a thing not seen to move in that stands in a corner of the room (its
  centre within CORNER_REACH of both walls) is furniture: labs keep bins and
  boxes there, a car's body fills a corner only at its start, and the
  formation's places are out in the room. With seven cars, N - 1 of them
  are seldom all confirmed in one scan (cars hide each other), and a box in
  a corner held a car's place for the whole run (furnished wedge, seeds
  0-2). A car that starts in a corner is one once it drives out.

Positions are relative to this car in the global frame, as perception gives
them; the map itself is in the room frame, so the car's own moves do not
shift it. Index-free: nothing depends on the order of the returns or of the
neighbours.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from carbot.perception import Neighbour, Perception

CELL = 0.05           # m: the map's resolution
EXTENT = 16.0         # m each way from the column: a room up to 30 m across
BODY_RADIUS = 0.08    # m about a fitted centre that a car's body (0.30 m wide) covers, fits' scatter allowed
SURFACE_MARGIN = 0.15  # m short of a return that a ray still counts as passing through empty room
NOISE_MARGIN = 0.06    # of the distance, if more: 6 sigma of the A1M8 far away (a return 3 sigma behind a
#                        surface, its ray cut 3 sigma short, still ends before another return 3 sigma in front)
SAME_PLACE = 0.15     # m: an unconfirmed thing seen again this close is the same thing
FITTED_SPREAD = 0.3   # m: how far apart one thing's fits from different sides may land
# Solid for the planner: each cell's evidence that something stands there. A scan's return adds HIT
# to its cell and the cells about it (the car's place in the room, from the column's fit, moves by
# 1-3 cm from scan to scan: a leg's returns land in one cell, then in the next); a ray that passes
# through a cell, near no return of that scan, takes PASS off. A 3 cm leg gets a return in some
# scans only and rays pass beside it through its 5 cm cell in the others: a grazing ray alone must
# not clear it (a car drove into a chair's leg when one did). A cell is solid at SOLID_LEVEL (two
# scans' returns: one is noise as far as the map goes), and what stood long and left (a car) is
# cleared after (EVIDENCE_CAP - SOLID_LEVEL) / PASS + 1 scans that see through it, about a second.
HIT, PASS = 3, 1
SOLID_LEVEL = 4
EVIDENCE_CAP = 9
SOLID_RADIUS = 2.0    # m around the car that solid cells are given to the planner within
RAY_STEP = CELL       # m between the points marked along a ray
MOVED_IN = 0.8        # the least share of a thing's returns on cells once seen empty that makes it a car
SURFACE_REACH = 0.04  # m beyond the fitted outline a return may lie and still be the thing's (noise, fit)
WALL_AGREE = 0.35     # m: the column's fit and a wall placing the car further apart than this: one is grossly off
WALL_BIN = 0.1        # m: a far wall's place is known to this...
WALL_SCANS = 3        # ...once this many scans have put it there
CORNER_REACH = 0.8    # m from both walls of a corner: a fitted centre there is a corner's object (the
#                       column's look-alikes stand 0.3-0.75 m from each wall, their fits a little deeper)


_OFFSETS = np.arange(-BODY_RADIUS, BODY_RADIUS + 1e-9, CELL / 2)
_DISK = np.array([(u, v) for u in _OFFSETS for v in _OFFSETS if np.hypot(u, v) <= BODY_RADIUS])


@dataclass(frozen=True)
class Belief:
    """One scan's candidates sorted out: what is planned with and what is not (for telemetry)."""

    cars: int          # moved in where the room was seen empty: cars
    unconfirmed: int   # never seen through, kept (fewer cars confirmed than the formation's others)
    static: int        # never seen through, left out: N - 1 cars are confirmed, these are furniture
    see_through: int   # a ray through the fitted centre now: no car's body there (legs, a chair)

    def to_json(self) -> dict:
        return {"cars": self.cars, "unconfirmed": self.unconfirmed, "static": self.static,
                "see_through": self.see_through}


class RoomMap:
    def __init__(self, others: int, length: float = 0.45, width: float = 0.30,
                 column_from: tuple[float, float] = (0.50, 0.50)):
        """`others`: how many other cars there are (the formation's places less one); `length`,
        `width`: the cars' outline; `column_from`: the column's centre from the east and the north wall."""
        self.others = others
        self.length, self.width = length, width
        self.column_from = column_from
        cells = int(round(2 * EXTENT / CELL))
        self._seen_empty = np.full((cells, cells), -np.inf)  # when a ray last passed through each cell
        self._scratch = np.zeros(cells * cells, dtype=bool)
        self._evidence = np.zeros(cells * cells, dtype=np.int16)  # that something stands there (HIT, PASS)
        # The nearest return of the last scan with one in each cell (room frame).
        self._where = np.full((cells * cells, 2), np.nan, dtype=np.float32)
        # A cell and the eight about it, as offsets of flat indices.
        self._next_to = (np.arange(-1, 2)[:, None] * cells + np.arange(-1, 2)).ravel()
        self._here: np.ndarray | None = None
        # How many scans put the west and the south wall at each WALL_BIN of the room frame (the east and
        # north ones are where the column says).
        self._far_walls: dict[str, Counter[int]] = {"west": Counter(), "south": Counter()}
        # The cells with a return in the last scan and in the one before (flat indices, each once).
        self._hit = self._hit_before = np.empty(0, dtype=np.intp)
        self._unconfirmed: list[tuple[np.ndarray, int]] = []  # room-frame place, scans it was seen in
        self._stood: list[np.ndarray] = []  # room-frame places where an unconfirmed thing stood (not gone since)
        self._static: list[np.ndarray] = []  # room-frame places: unmoved once every other car was confirmed
        self.belief: Belief | None = None
        # The last scan's things fitted as cars, each with what it is believed to be: "car",
        # "unconfirmed" (kept), "static" or "see_through" (left out).
        self.kinds: list[tuple[Neighbour, str]] = []
        # The last scan's unconfirmed things kept, likeliest first; None if it was not sorted (no place).
        self.unconfirmed: list[Neighbour] | None = None
        # And the things it fitted as cars and left out as furniture: not a car's misfit this once (a ray
        # through a fit's centre), after which the memory brings the car back where it stood.
        self.left_out: list[Neighbour] = []

    def update(self, seen: Perception, scan_angle: np.ndarray, scan_distance: np.ndarray, now: float) -> Perception:
        """`seen` (ok, with the column's place) with its neighbours sorted out; the scan (body frame)
        laid into the map. Without the column's place the car's position is not known: unchanged."""
        here = None if not seen.ok or seen.column is None or seen.heading is None else self._position(seen)
        if here is None:
            self.unconfirmed, self.left_out = None, []
            return seen
        for wall in seen.walls:
            if wall.side in self._far_walls:
                axis = 0 if wall.side == "west" else 1
                self._far_walls[wall.side][round((float(here[axis]) - wall.distance) / WALL_BIN)] += 1
        distance = np.asarray(scan_distance, dtype=float)
        valid = np.isfinite(distance) & (distance > 0)
        angle, distance = np.asarray(scan_angle, dtype=float)[valid] + seen.heading, distance[valid]
        direction = np.array([np.cos(angle), np.sin(angle)])  # each ray's, global frame
        returns = (distance * direction).T  # relative
        landed = here + returns  # room frame
        landed_cells, in_map = self._cells(landed)
        points, cells = landed[in_map], landed_cells[in_map]
        # A cell that holds a return, or is next to one, is not empty, whatever ray grazed it: the
        # surface of a bin or a box seen from one side and then another is never marked empty.
        near_hit = (cells[:, None] + self._next_to).ravel()
        scratch = self._scratch  # all False between updates: marked and cleared here, no sorting
        window = self._mark_rays(here, direction, distance)
        scratch[near_hit] = False
        places = here + np.array([(n.x, n.y) for n in seen.neighbours]).reshape(-1, 2)
        # What stood unmoved at a place a ray now passes through (its very centre: a far fit's disk
        # jitters off it), and nothing is fitted at now, has gone.
        # (Both lists at once, and the disks about the places too: a handful of places each, numpy's
        # calls cost more than the work.)
        remembered = np.array(self._static + self._stood).reshape(-1, 2)
        apart = _distances(places, remembered)
        passed_at = self._passed_at(np.concatenate([remembered, (places[:, None, :] + _DISK).reshape(-1, 2)]))
        gone = passed_at[:len(remembered)] & ~np.any(apart < SAME_PLACE, axis=0)
        count = len(self._static)
        self._static = [p for p, left in zip(self._static, gone[:count]) if not left]
        self._stood = [p for p, left in zip(self._stood, gone[count:]) if not left]
        see_through = np.any(passed_at[len(remembered):].reshape(-1, len(_DISK)), axis=1)
        apart, count = apart[:, ~gone], len(self._static)
        static = np.any(apart[:, :count] < SAME_PLACE, axis=1)
        # Furniture is fitted up to FITTED_SPREAD off where it was made furniture, seen from another side
        # (not a car that moved in beside it).
        by_static = np.any(apart[:, :count] < FITTED_SPREAD, axis=1)
        stood = np.any(apart[:, count:] < SAME_PLACE, axis=1)
        # The share of the returns each was fitted to (those inside the map) on cells once seen empty.
        surface = self._surface(seen.neighbours, returns) & in_map
        fitted = surface.sum(axis=1)
        on_empty = (surface & np.isfinite(self._seen_empty.ravel()[landed_cells])).sum(axis=1)
        moved_in = (fitted > 0) & (on_empty / np.maximum(fitted, 1) >= MOVED_IN)
        cars, unconfirmed, kinds = [], [], []
        for n, place, through, on_static, beside, moved, there in zip(seen.neighbours, places, see_through, static,
                                                                     by_static, moved_in, stood):
            if through:
                kinds.append((n, "see_through"))
            elif on_static:
                kinds.append((n, "static"))
            # Seen standing there unmoved before, it has not moved in, whatever ray grazed its far side
            # since: a bin seen from one side, then from the other, where rays passed beside it.
            elif moved and not there:
                cars.append(n)
                kinds.append((n, "car"))
            elif beside or self._in_corner(place):
                kinds.append((n, "static"))
            else:
                unconfirmed.append((n, place, there))
        # Once a scan however many rays pass through a cell: the rays' window of the grids, cell by cell.
        size = self._seen_empty.shape[0]
        passed, evidence = scratch.reshape(size, size)[window], self._evidence.reshape(size, size)[window]
        # Not where something has stood in earlier scans: a ray grazing a box's face (its place 1-3 cm
        # off from scan to scan, a far one's more with the heading's error) would make the face room seen
        # empty, and the box, seen from the front next, a car that moved in (seed 2 of the furnished T).
        self._seen_empty[window][passed & (evidence < SOLID_LEVEL)] = now
        evidence -= passed * np.minimum(evidence, PASS)  # PASS off, down to 0
        # Fancy-indexed, so once a scan however many returns share a cell.
        self._evidence[near_hit] = np.minimum(self._evidence[near_hit] + HIT, EVIDENCE_CAP)
        # The nearest return in each cell, whatever the order of the returns: the first of each
        # cell's run, sorted by cell, then distance.
        first = np.lexsort((points[:, 1], points[:, 0], np.hypot(*(points - here).T), cells))
        by_cell = cells[first]
        starts = np.ones(len(by_cell), dtype=bool)  # a run starts at the first and wherever the cell changes
        starts[1:] = by_cell[1:] != by_cell[:-1]
        at = np.flatnonzero(starts)
        self._where[by_cell[at]] = points[first[at]]
        self._hit_before, self._hit = self._hit, by_cell[at]
        self._here = here
        scratch.reshape(size, size)[window] = False
        if len(cars) >= self.others:
            # Every other car is confirmed in this scan: what else stands unmoved is furniture, for good
            # (a car hidden later must not leave its slot to a bin that passes for one).
            # And wherever a thing has stood unmoved (`_stood`) that this scan did not fit, or fitted off
            # where it stood (seen from another side, a bin's outline is fitted up to 0.2 m off), but not
            # near a car confirmed now (where it stood before it moved).
            stood = np.array(self._stood).reshape(-1, 2)
            cars_at = np.array([here + (n.x, n.y) for n in cars]).reshape(-1, 2)
            apart = _distances(stood, cars_at).min(axis=1, initial=np.inf)
            new = [*(place for _, place, _ in unconfirmed), *stood[apart >= FITTED_SPREAD]]
            known = _near_each(np.array(new).reshape(-1, 2), self._static)
            self._static += [p for p, is_static in zip(new, known) if not is_static]
        counted = self._count(unconfirmed)
        room = max(self.others - len(cars), 0)
        # The ones seen in the most scans first; ties by distance, so that the order of the neighbours
        # does not matter.
        ranked = [n for (n, _, _), _ in sorted(zip(unconfirmed, counted),
                                            key=lambda x: (-x[1], x[0][0].range, x[0][0].bearing))]
        kept = self.unconfirmed = ranked[:room]
        kinds += [(n, "unconfirmed") for n in kept] + [(n, "static") for n in ranked[room:]]
        self.kinds = kinds
        self.left_out = [n for n, kind in kinds if kind == "static"]
        believed = [kind for _, kind in kinds]
        self.belief = Belief(*(believed.count(kind) for kind in ("car", "unconfirmed", "static", "see_through")))
        return replace(seen, neighbours=tuple(sorted(cars + kept, key=lambda n: (n.range, n.bearing))))

    def _position(self, seen: Perception) -> np.ndarray | None:
        """The lidar in the room frame: on each axis from the wall that places the column (east, north)
        where one was found, else from the column's fit; None where the two disagree by more than
        WALL_AGREE. A far column's fit rests on two or three returns (one of them may be a mixed pixel:
        25 cm off at 8 m), a wall's on dozens; laid down that far off, a box's returns fall where rays
        passed, a car that moved in. A wall grossly off is a shelf's face or a corridor through a door."""
        here = -np.asarray(seen.column, dtype=float)
        walls = {wall.side: wall.distance for wall in seen.walls}
        for axis, side in enumerate(("east", "north")):
            if side in walls:
                by_wall = self.column_from[axis] - walls[side]
                if abs(by_wall - here[axis]) > WALL_AGREE:
                    return None
                here[axis] = by_wall
        return here

    def solid(self, radius: float = SOLID_RADIUS) -> np.ndarray:
        """Where something is believed to stand (evidence SOLID_LEVEL or more, a return landed
        there), within `radius` (m) of the car: each such cell's `_where`, relative to the car
        (global frame), as of the last update. A chair's leg or a post 3 cm thick gets a return in
        some scans only; the planner keeps clear of it in every one."""
        if self._here is None:
            return np.empty((0, 2))
        size = self._seen_empty.shape[0]
        # Plain floats: two coordinates, numpy's calls cost more than the work.
        lo = [min(max(math.floor((at - radius + EXTENT) / CELL), 0), size - 1) for at in self._here]
        hi = [min(max(math.floor((at + radius + EXTENT) / CELL), 0), size - 1) + 1 for at in self._here]
        evidence = self._evidence.reshape(size, size)[lo[0]:hi[0], lo[1]:hi[1]]
        where = self._where.reshape(size, size, 2)[lo[0]:hi[0], lo[1]:hi[1]]
        solid = ((evidence >= SOLID_LEVEL) & np.isfinite(where[..., 0])).ravel()
        # Cell by cell (a copy of the window, 6k cells): numpy's boolean indexing of the window itself
        # is several times slower.
        return np.compress(solid, where.reshape(-1, 2), axis=0).astype(float) - self._here

    def hit_before(self, radius: float = SOLID_RADIUS) -> np.ndarray:
        """Where the scan before the last had a return, within `radius` (m) of the car (relative to it,
        global frame, as of the last update). A young map (a closer look's) has not yet the evidence
        that makes a chair's leg solid: seen by one scan and missed by the next, a leg 0.67 m off was
        driven into (furnished T, seed 22)."""
        if self._here is None:
            return np.empty((0, 2))
        near = self._where[self._hit_before].astype(float) - self._here
        return near[np.hypot(near[:, 0], near[:, 1]) <= radius]

    def _in_corner(self, place: np.ndarray) -> bool:
        """Whether a room-frame place is within CORNER_REACH of a wall on each axis (of the walls placed).
        A far wall is the innermost place WALL_SCANS scans put it at: perception's is the outermost line,
        and through a door the corridor's far wall 1.3 m beyond is, in every scan of a car facing the
        door for minutes (furnished wedge, seed 0); a shelf's face along the wall, with the wall behind
        it hidden, puts it a shelf's depth in, and the corner reaches as far out."""
        walls = [(self.column_from[axis], max((b * WALL_BIN for b, n in self._far_walls[side].items()
                                               if n >= WALL_SCANS), default=None))
                 for axis, side in enumerate(("west", "south"))]
        return all(any(wall is not None and abs(at - wall) <= CORNER_REACH for wall in pair)
                   for at, pair in zip(place.tolist(), walls))

    def _seen_there(self, place: np.ndarray) -> bool:
        return bool(_near_each(place[None], self._stood)[0])

    def _count(self, unconfirmed: list[tuple[Neighbour, np.ndarray, bool]]) -> list[int]:
        """How many scans each unconfirmed thing (neighbour, place, whether it stood there before) has
        been seen in, at about its place (this one too); where each stands noted (`_seen_there`)."""
        places, previous = [place for _, place, _ in unconfirmed], self._unconfirmed
        near = _close(np.array(places).reshape(-1, 2), [p for p, _ in previous]).tolist()
        counts = [1 + max((k for (_, k), close in zip(previous, row) if close), default=0) for row in near]
        self._unconfirmed = list(zip(places, counts))
        # One noted in this loop counts too (two fits this close in one scan are one thing).
        for _, place, there in unconfirmed:
            if not there and not self._seen_there(place):
                self._stood.append(place)
        return counts

    def _mark_rays(self, here: np.ndarray, direction: np.ndarray, distance: np.ndarray) -> tuple[slice, slice]:
        """Mark in the scratch grid the cells of points every RAY_STEP along every ray (`direction`:
        cosines, sines), from the lidar to a margin short of its return (room frame, inside the map);
        the rows and columns that hold them."""
        reach = distance - np.maximum(SURFACE_MARGIN, NOISE_MARGIN * distance)
        if not len(reach) or reach.max() < RAY_STEP:
            return slice(0, 0), slice(0, 0)
        steps = np.arange(RAY_STEP, float(reach.max()) + RAY_STEP / 2, RAY_STEP)
        # Only the points a ray reaches (~16k a scan; a grid of every ray by the longest one's steps
        # is half again as many), ray after ray: each ray's steps below its reach, in place.
        counts = np.searchsorted(steps, reach)
        ends = np.cumsum(counts)
        step = steps.take(np.arange(ends[-1]) - np.repeat(ends - counts, counts))
        grid = np.repeat(direction, counts, axis=1)  # rows, columns
        grid *= step
        grid += here[:, None]
        grid += EXTENT
        grid /= CELL
        # Truncating is flooring where it matters: a negative coordinate is outside either way. In 32
        # bits, which numpy converts to three times faster (one too far for them becomes the most
        # negative: outside too).
        cells, size = grid.astype(np.int32), self._seen_empty.shape[0]
        # No coordinate is further from the lidar's than the longest step along the steepest direction
        # (rounding is monotonic): with the map's edge beyond that, every point is inside (a room well
        # inside the map), none to check.
        farthest = float(np.abs(direction).max()) * float(steps[-1])
        if (here.min() - farthest + EXTENT) / CELL < 1 or (here.max() + farthest + EXTENT) / CELL >= size - 1:
            inside = (cells >= 1) & (cells < size - 1)
            cells = np.compress(inside[0] & inside[1], cells, axis=1)
        if not cells.shape[1]:
            return slice(0, 0), slice(0, 0)
        self._scratch[(cells[0] * size + cells[1]).astype(np.intp)] = True
        (row, column), (last_row, last_column) = cells.min(axis=1), cells.max(axis=1)
        return slice(int(row), int(last_row) + 1), slice(int(column), int(last_column) + 1)

    def _surface(self, neighbours: tuple[Neighbour, ...], returns: np.ndarray) -> np.ndarray:
        """Which returns (relative, global frame) lie within a car's outline fitted at each neighbour:
        what it was fitted to (neighbour x return)."""
        x, y, yaw = np.array([(n.x, n.y, n.yaw) for n in neighbours]).reshape(-1, 3).T[:, :, None]
        dx, dy = returns[:, 0] - x, returns[:, 1] - y
        c, s = np.cos(yaw), np.sin(yaw)
        along, across = np.abs(c * dx + s * dy), np.abs(c * dy - s * dx)
        return (along <= self.length / 2 + SURFACE_REACH) & (across <= self.width / 2 + SURFACE_REACH)

    def _passed_at(self, points: np.ndarray) -> np.ndarray:
        """Whether a ray of this scan passed through each point's cell (room frame; False outside the map)."""
        cells, inside = self._cells(points)
        return self._scratch[cells] & inside

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat grid indices of points (room frame), of the map's edge cells where outside it; and
        which points are inside the map, a cell's neighbours too."""
        index, size = np.floor((points + EXTENT) / CELL).astype(int), self._seen_empty.shape[0]
        inside = (index >= 1) & (index < size - 1)
        index = np.minimum(np.maximum(index, 0), size - 1)  # np.clip's checks cost more, on a handful of points
        return index[..., 0] * size + index[..., 1], inside[..., 0] & inside[..., 1]


def _near_each(points: np.ndarray, places: list[np.ndarray] | np.ndarray) -> np.ndarray:
    """Whether one of `places` is within SAME_PLACE of each of `points`: the same thing."""
    return np.any(_close(points, places), axis=1)


def _close(points: np.ndarray, places: list[np.ndarray] | np.ndarray) -> np.ndarray:
    """Which of `places` are within SAME_PLACE of each of `points` (points x places): the same thing."""
    return _distances(points, places) < SAME_PLACE


def _distances(points: np.ndarray, places: list[np.ndarray] | np.ndarray) -> np.ndarray:
    """The distance from each of `points` to each of `places` (points x places)."""
    offset = points[:, None, :] - np.asarray(places).reshape(1, -1, 2)
    return np.hypot(offset[..., 0], offset[..., 1])
