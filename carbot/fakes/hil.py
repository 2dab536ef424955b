"""Hardware in the loop: simulated cars driven through their devices' real protocols.

    with HilWorld(load_scene("lab6x5")) as world:
        car = world.add_car("a")       # a FakeRPLidar looking from car a, a FakePigpiod that drives it
        # carbot run --lidar {car.port} --pigpio {car.pigpio_address}
        car.pose, car.trajectory, world.collisions(), world.min_car_distance()

A physics thread advances every simulated car every `dt` (real time, on
time.monotonic) from the pulses its FakePigpiod emits: the steering pulse
gives the steering angle and the ESC pulse the target speed, both through the
car's calibration (the inverses in carbot.drivers.calibration); the speed
follows the target with the bicycle's first-order lag. Each pulse change is
applied at the time pigpiod recorded it, and the motion between changes is the
bicycle's closed form, so a late tick loses nothing. The lidar of each car
ray-casts the scene the physics thread moves.

What is modelled, and what is not (a model of the car, not of carbot's needs):
- The ESC is taken as armed from the start; neutral and pulses off (its
  signal-loss cut-off) both let the car slow down by the same lag, whether
  a real ESC would coast or drag-brake. Below STILL_SPEED with no throttle,
  the car stands still, as friction would have it.
- Reverse: an ESC whose calibration says `double_tap` is in forward/brake/
  reverse mode (a reverse pulse brakes until brake, neutral, reverse; a
  forward pulse starts that over); any other reverses at once. Braking is
  the same lag towards 0 as neutral.
- The servo reaches its pulse's angle at once (a real one takes ~30 ms for
  the full 0.35 rad); with pulses off it stays where it was, as an unpowered
  servo does. The speed is limited to the bicycle's max_speed.
- Cars pass through each other and through walls: contacts are recorded
  (`collisions`, `min_distances`), not resolved.
- A revolution is ray-cast from one instant's scene; the real head sees the
  car move during its 0.18 s turn.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carbot.drive_config import DriveConfig
from carbot.drivers.calibration import steering_angle, throttle_speed
from carbot.fakes.pigpiod import FakePigpiod, PulseChange
from carbot.fakes.rplidar import FakeRPLidar
from carbot.kinematics import Bicycle, BicycleConfig, CarState, Pose
from carbot.kinematics.geometry import edges, line_sides, point_segment_distances, segment_distances
from carbot.world import A1M8, RawScan, Scene, WorldScanSource

TOUCHING = 1e-9  # m: nearer is contact; sides that lie along each other meet at rounding noise, not at 0
STILL_SPEED = 1e-4  # m/s; the lag alone never reaches 0, and 0.1 mm/s would coast a further 25 µm


@dataclass(frozen=True)
class Contact:
    """Car `car`'s body began to touch or overlap `other` at monotonic time `t` (to within one tick).

    `other` is another car's name, "walls", or the scene file's key of a fixed
    object: "column", "boxes[0]", "posts[1]", "chairs[2]".
    """

    t: float
    car: str
    other: str


class HilCar:
    """One simulated car: its two fakes, and its motion as the physics thread integrates it."""

    def __init__(self, name: str, config: DriveConfig, state: CarState, t: float, changes: deque[PulseChange],
                 lidar: FakeRPLidar, pigpiod: FakePigpiod, lock: threading.Lock):
        self.name = name
        self.config = config
        self.lidar = lidar
        self.pigpiod = pigpiod
        self._lock = lock
        self._changes = changes  # filled by the fake pigpiod's on_change, drained by the physics thread
        self._state = state
        self._t = t  # the time the state is for
        self._steering = 0.0
        self._target_speed = 0.0
        self._braked = False  # a forward/brake/reverse ESC: it has braked on a reverse pulse ...
        self._reverse_ready = False  # ... and seen neutral since, so the next reverse pulse reverses
        self._trajectory = [(t, state.x, state.y, state.yaw)]
        self._odometer = 0.0

    @property
    def port(self) -> str:
        """The lidar's serial port: the stable link if one was asked for, else the pty."""
        return self.lidar.port

    @property
    def pigpio_address(self) -> str:
        return f"{self.pigpiod.host}:{self.pigpiod.port}"

    @property
    def state(self) -> CarState:
        with self._lock:
            return self._state

    @property
    def pose(self) -> Pose:
        return self.state.pose

    @property
    def trajectory(self) -> list[tuple[float, float, float, float]]:
        """(monotonic time, x, y, yaw): the start, then the pose after every tick in which the car moved."""
        with self._lock:
            return list(self._trajectory)

    @property
    def odometer(self) -> float:
        """Path length (m) of the body's centre, forwards and backwards alike."""
        with self._lock:
            return self._odometer

    def _advance(self, now: float, bicycle: Bicycle) -> bool:
        """Integrate up to `now`, piece by piece between the pulse changes; True if the car moved."""
        before = self._state
        t = self._t
        while self._changes and self._changes[0].t <= now:
            change = self._changes.popleft()
            if change.t > t:
                self._drive(bicycle, change.t - t)
                t = change.t
            self._apply(change)
        self._drive(bicycle, now - t)
        self._t = now
        if self._state.pose == before.pose:
            return False
        self._odometer += math.hypot(self._state.x - before.x, self._state.y - before.y)
        self._trajectory.append((now, self._state.x, self._state.y, self._state.yaw))
        return True

    def _apply(self, change: PulseChange) -> None:
        if change.gpio == self.config.steering.gpio and change.width:
            self._steering = steering_angle(self.config.steering, change.width)
        elif change.gpio == self.config.throttle.gpio:
            self._target_speed = self._esc(throttle_speed(self.config.throttle, change.width))

    def _esc(self, speed: float) -> float:
        """The speed the ESC drives at for a commanded one.

        A calibration with `reverse: double_tap` is for an ESC in forward/brake/
        reverse mode: from forward (or power-on) its first reverse pulse brakes,
        and only a reverse pulse after brake and neutral reverses, until a
        forward pulse. Any other ESC reverses at once.
        """
        if self.config.throttle.reverse != "double_tap":
            return speed
        if speed > 0:
            self._braked = self._reverse_ready = False
        elif speed < 0 and not self._reverse_ready:
            self._braked = True
            return 0.0
        elif speed == 0 and self._braked:
            self._reverse_ready = True
        return speed

    def _drive(self, bicycle: Bicycle, dt: float) -> None:
        if dt <= 0 or (self._state.speed == 0.0 and self._target_speed == 0.0):
            return  # standing still: integrating would only add rounding to the pose
        state = bicycle.drive(self._state, self._steering, self._target_speed / bicycle.config.max_speed, dt)
        if self._target_speed == 0.0 and abs(state.speed) < STILL_SPEED:
            state = state._replace(speed=0.0)
        self._state = state


class _LockedSource:
    """A car's view, cast under the world's lock so that one revolution sees one instant of the scene."""

    def __init__(self, source: WorldScanSource, lock: threading.Lock):
        self._source = source
        self._lock = lock

    def next_revolution(self) -> RawScan:
        with self._lock:
            return self._source.next_revolution()


class HilWorld:
    """A Scene, its simulated cars and the physics thread that moves them; a context manager."""

    def __init__(self, scene: Scene, *, dt: float = 0.01, bicycle: BicycleConfig | None = None,
                 sensor: A1M8 | None = None):
        if not dt > 0:
            raise ValueError(f"dt must be positive, not {dt}")
        self.scene = scene
        self.dt = dt
        self.bicycle = Bicycle(bicycle)
        self.sensor = sensor or A1M8()
        self._lock = threading.Lock()
        self._cars: dict[str, HilCar] = {}
        self._clearances = Clearances(scene, time.monotonic())
        self._closed = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hil-physics", daemon=True)
        self._thread.start()

    def add_car(self, name: str, drive_config: DriveConfig | None = None, *, seed: int = 0,
                link: str | Path | None = None) -> HilCar:
        """Simulate the scene's car `name`: its lidar on a pty (or `link`), its pigpiod on 127.0.0.1.

        `drive_config` is the car's true wiring and calibration (GPIOs,
        steering and speed tables), which the simulated car obeys.
        """
        config = drive_config or DriveConfig()
        with self._lock:
            self._refuse(name)
            state = CarState(*self.scene.pose(name), 0.0)
        changes: deque[PulseChange] = deque()
        pigpiod = FakePigpiod(on_change=changes.append).start()
        try:
            source = _LockedSource(WorldScanSource(self.scene, name, self.sensor, seed), self._lock)
            lidar = FakeRPLidar(source, link=link, seed=seed)
        except BaseException:
            pigpiod.close()
            raise
        car = HilCar(name, config, state, time.monotonic(), changes, lidar, pigpiod, self._lock)
        try:
            with self._lock:
                self._refuse(name)  # again: the fakes started unlocked, and close() or a twin add_car may have come
                self._cars[name] = car
        except (RuntimeError, ValueError):
            lidar.close()
            pigpiod.close()
            raise
        return car

    def _refuse(self, name: str) -> None:
        """Raise if car `name` cannot be added now; call under the lock."""
        if self._closed:
            raise RuntimeError("the world is closed")
        if name in self._cars:
            raise ValueError(f"car {name!r} is simulated already")

    def collisions(self) -> list[Contact]:
        """Every contact so far, in order: a car touching or overlapping another car, a wall or an object."""
        with self._lock:
            return list(self._clearances.contacts)

    def min_distances(self) -> dict[tuple[str, str], float]:
        """The least body distance (m) seen so far, 0 for contact: (car, other car) in scene order,
        and (car, "walls" or a fixed object's key) for every car of the scene."""
        with self._lock:
            return self._clearances.least()

    def min_car_distance(self) -> float:
        """The least distance (m) seen so far between any two car bodies; inf with one car."""
        with self._lock:
            return self._clearances.closest_cars()

    def close(self) -> None:
        """Stop the physics, then the fakes. Safe to call twice."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            cars = list(self._cars.values())
        self._stop.set()
        self._thread.join()
        for car in cars:
            car.lidar.close()
            car.pigpiod.close()

    def __enter__(self) -> HilWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _run(self) -> None:
        next_tick = time.monotonic()
        while True:
            next_tick += self.dt
            if self._stop.wait(max(0.0, next_tick - time.monotonic())):
                return
            now = time.monotonic()
            next_tick = max(next_tick, now)  # a late tick has integrated what passed; no hurrying to catch up
            with self._lock:
                moved = [name for name, car in self._cars.items() if car._advance(now, self.bicycle)]
                for name in moved:
                    self.scene.set_pose(name, self._cars[name]._state.pose)
                self._clearances.update(now, moved)


class Clearances:
    """The least distance seen between each car's body and everything else, and contacts as they begin.

    Exact distances between outlines, computed for a car that moved against
    everything at once (its 4 sides against every wall, block and car side
    in one array operation), so that a swarm costs a few array operations
    per car and tick. Walls are the room's sides; blocks (column, boxes,
    square legs) and cars are convex and counter-clockwise, as
    geometry.rectangle makes them.
    """

    def __init__(self, scene: Scene, now: float):
        self._scene = scene
        self._names = scene.car_names
        blocks = [corners for _, corners in scene.blocks]
        self._block_keys = [key for key, _ in scene.blocks]
        self._circle_keys = [key for key, _, _ in scene.circles]
        self._circle_centres = np.array([c for _, c, _ in scene.circles], dtype=float).reshape(-1, 2)
        self._circle_radii = np.array([r for _, _, r in scene.circles], dtype=float)
        self._fixed_keys = ["walls"] + self._block_keys + self._circle_keys
        room_starts, room_vectors = scene.walls  # a door's gap is no wall: a car may stand in it
        block_edges = [edges(b) for b in blocks]
        self._block_starts = np.vstack([np.empty((0, 2))] + [s for s, _ in block_edges])
        self._block_vectors = np.vstack([np.empty((0, 2))] + [v for _, v in block_edges])
        self._block_firsts = np.array([b[0] for b in blocks], dtype=float).reshape(-1, 2)
        self._room_starts, self._room_vectors = room_starts, room_vectors
        sides = [len(b) for b in blocks] + [4] * len(self._names)
        # Where each polygon's sides begin in the stacked arrays: walls first, then blocks, then cars.
        self._polygon_offsets = np.concatenate([[0], np.cumsum(sides)[:-1]]).astype(int)
        self._segment_offsets = np.concatenate([[0], len(room_starts) + self._polygon_offsets]).astype(int)
        self._least = {name: np.full(len(self._fixed_keys), math.inf) for name in self._names}
        self._touching = {name: np.zeros(len(self._fixed_keys), dtype=bool) for name in self._names}
        self._pairs = {(a, b): math.inf for i, a in enumerate(self._names) for b in self._names[i + 1:]}
        self._pairs_touching: set[tuple[str, str]] = set()
        self.contacts: list[Contact] = []
        self.update(now, self._names)

    def least(self) -> dict[tuple[str, str], float]:
        out = dict(self._pairs)
        for name, least in self._least.items():
            for key, d in zip(self._fixed_keys, least):
                out[(name, key)] = min(float(d), out.get((name, key), math.inf))
        return out

    def closest_cars(self) -> float:
        return min(self._pairs.values(), default=math.inf)

    def update(self, now: float, moved: list[str]) -> None:
        if not moved:
            return
        outlines = np.array([self._scene.outline(name) for name in self._names])  # N x 4 x 2
        car_vectors = np.roll(outlines, -1, axis=1) - outlines
        polygon_starts = np.vstack([self._block_starts, outlines.reshape(-1, 2)])
        polygon_vectors = np.vstack([self._block_vectors, car_vectors.reshape(-1, 2)])
        rows = [self._names.index(name) for name in moved]
        k = len(rows)
        own_starts, own_vectors = outlines[rows].reshape(-1, 2), car_vectors[rows].reshape(-1, 2)  # 4k x 2

        # The moved cars' sides against every wall, block and car side at once.
        nearest = segment_distances(own_starts, own_vectors, np.vstack([self._room_starts, polygon_starts]),
                                    np.vstack([self._room_vectors, polygon_vectors]))
        per_outline = np.minimum.reduceat(nearest.reshape(k, 4, -1).min(axis=1), self._segment_offsets, axis=1)
        walls = np.where(self._scene.on_the_floor(own_starts).reshape(k, 4).all(axis=1), per_outline[:, 0], 0.0)

        # Overlap with no sides crossing: a corner of a block or car, or a circle's centre, inside a moved
        # car, or a moved car's centre inside a block or car (all of them convex, counter-clockwise).
        points = np.vstack([self._block_firsts, outlines[:, 0], self._circle_centres])
        in_moved = (line_sides(own_starts, own_vectors, points) > 0).reshape(len(points), k, 4).all(axis=2).T
        centres = outlines[rows].mean(axis=1)
        in_polygon = np.logical_and.reduceat(line_sides(polygon_starts, polygon_vectors, centres) > 0,
                                             self._polygon_offsets, axis=1)
        n_polygons = in_polygon.shape[1]
        polygons = np.where(in_moved[:, :n_polygons] | in_polygon, 0.0, per_outline[:, 1:])

        to_circles = point_segment_distances(self._circle_centres, own_starts, own_vectors)
        to_circles = to_circles.reshape(len(self._circle_radii), k, 4).min(axis=2).T
        circles = np.where(in_moved[:, n_polygons:], 0.0, np.maximum(to_circles - self._circle_radii, 0.0))

        blocks = len(self._block_keys)
        walls, polygons, circles = (np.where(d < TOUCHING, 0.0, d) for d in (walls, polygons, circles))
        for row, name in enumerate(moved):
            self._record_fixed(now, name, np.concatenate([[walls[row]], polygons[row, :blocks], circles[row]]))
            self._record_cars(now, name, polygons[row, blocks:])

    def _record_fixed(self, now: float, name: str, distances: np.ndarray) -> None:
        before = self._touching_keys(self._touching[name])
        np.minimum(self._least[name], distances, out=self._least[name])
        self._touching[name] = distances == 0.0
        # Several records share a key (the four legs of a chair): a contact is per key.
        began = self._touching_keys(self._touching[name]) - before
        self.contacts += [Contact(now, name, key) for key in dict.fromkeys(self._fixed_keys) if key in began]

    def _touching_keys(self, touching: np.ndarray) -> set[str]:
        return {self._fixed_keys[i] for i in np.flatnonzero(touching)}

    def _record_cars(self, now: float, name: str, distances: np.ndarray) -> None:
        for other, d in zip(self._names, distances):
            if other == name:
                continue
            pair = (name, other) if self._names.index(name) < self._names.index(other) else (other, name)
            self._pairs[pair] = min(self._pairs[pair], float(d))
            if d > 0.0:
                self._pairs_touching.discard(pair)
            elif pair not in self._pairs_touching:
                self._pairs_touching.add(pair)
                self.contacts.append(Contact(now, *pair))
