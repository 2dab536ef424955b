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
- Reverse pulses reverse at once; the forward/brake/reverse ESC mode that
  needs carbot's double tap is not modelled.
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
from functools import partial
from pathlib import Path

import numpy as np

from carbot.drivers.calibration import steering_angle, throttle_speed
from carbot.drivers.servos import DriveConfig
from carbot.fakes.pigpiod import FakePigpiod, PulseChange
from carbot.fakes.rplidar import FakeRPLidar
from carbot.world import A1M8, Bicycle, BicycleConfig, CarState, Pose, RawScan, Scene, WorldScanSource
from carbot.world.geometry import (contains, convex_distance, edges, point_segment_distances,
                                   segment_distances)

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
            self._target_speed = throttle_speed(self.config.throttle, change.width)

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
        self._clearances = _Clearances(scene, time.monotonic())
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
            if self._closed:
                raise RuntimeError("the world is closed")
            if name in self._cars:
                raise ValueError(f"car {name!r} is simulated already")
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
        with self._lock:
            self._cars[name] = car
        return car

    @property
    def cars(self) -> dict[str, HilCar]:
        with self._lock:
            return dict(self._cars)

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
        cars = set(self.scene.car_names)
        return min((d for (a, b), d in self.min_distances().items() if a in cars and b in cars), default=math.inf)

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


class _Clearances:
    """The least distance seen between each car's body and everything else, and contacts as they begin.

    Every distance is exact; a pair is recomputed, when a car has moved, only
    if a bounding-circle test says it may now be nearer than its least so far
    or it is in contact, so a swarm costs a few array operations per tick.
    The walls are one record (they surround everything, no bound helps).
    """

    def __init__(self, scene: Scene, now: float):
        self._scene = scene
        self._room_edges = edges(scene.room)
        solids = [(key, corners, corners.mean(axis=0), _radius(corners)) for key, corners in scene.blocks]
        self._keys = ["walls"] + [key for key, *_ in solids] + [key for key, _, _ in scene.circles]
        self._distances = ([self._walls] + [partial(_block_distance, corners) for _, corners, _, _ in solids]
                           + [partial(_circle_distance, centre, radius) for _, centre, radius in scene.circles])
        self._centres = np.array([[0.0, 0.0]] + [c for _, _, c, _ in solids] + [c for _, c, _ in scene.circles])
        self._radii = np.array([math.inf] + [r for *_, r in solids] + [r for _, _, r in scene.circles])
        names = scene.car_names
        self._least = {name: np.full(len(self._keys), math.inf) for name in names}
        self._touching = {name: np.zeros(len(self._keys), dtype=bool) for name in names}
        self._pairs = {(a, b): math.inf for i, a in enumerate(names) for b in names[i + 1:]}
        self._pairs_touching: set[tuple[str, str]] = set()
        self.contacts: list[Contact] = []
        self.update(now, names)

    def least(self) -> dict[tuple[str, str], float]:
        out = dict(self._pairs)
        for name, least in self._least.items():
            for key, d in zip(self._keys, least):
                out[(name, key)] = min(float(d), out.get((name, key), math.inf))
        return out

    def update(self, now: float, moved: list[str]) -> None:
        if not moved:
            return
        bodies = {name: self._body(name) for name in self._scene.car_names}
        for name in moved:
            self._update_fixed(now, name, *bodies[name])
        moved_set = set(moved)
        for (a, b), least in self._pairs.items():
            if a not in moved_set and b not in moved_set:
                continue
            (outline_a, centre_a, radius_a), (outline_b, centre_b, radius_b) = bodies[a], bodies[b]
            touching = (a, b) in self._pairs_touching
            if not touching and math.dist(centre_a, centre_b) - radius_a - radius_b > least:
                continue
            d = convex_distance(outline_a, outline_b)
            self._pairs[(a, b)] = min(least, d)
            if d == 0.0 and not touching:
                self._pairs_touching.add((a, b))
                self.contacts.append(Contact(now, a, b))
            elif d > 0.0:
                self._pairs_touching.discard((a, b))

    def _body(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        outline = self._scene.outline(name)
        centre = outline.mean(axis=0)
        return outline, centre, _radius(outline)

    def _update_fixed(self, now: float, name: str, outline: np.ndarray, centre: np.ndarray, radius: float) -> None:
        least, touching = self._least[name], self._touching[name]
        before = self._touching_keys(touching)
        bound = np.hypot(*(self._centres - centre).T) - self._radii - radius
        for i in np.flatnonzero((bound <= least) | touching):
            d = self._distances[i](outline)
            least[i] = min(least[i], d)
            touching[i] = d == 0.0
        # Several records share a key (the four legs of a chair): a contact is per key.
        began = self._touching_keys(touching) - before
        self.contacts += [Contact(now, name, key) for key in dict.fromkeys(self._keys) if key in began]

    def _touching_keys(self, touching: np.ndarray) -> set[str]:
        return {self._keys[i] for i in np.flatnonzero(touching)}

    def _walls(self, outline: np.ndarray) -> float:
        if not contains(self._scene.room, outline).all():
            return 0.0  # through a wall, or outside the room altogether
        return float(segment_distances(*edges(outline), *self._room_edges).min())


def _block_distance(corners: np.ndarray, outline: np.ndarray) -> float:
    return convex_distance(outline, corners)


def _circle_distance(centre: np.ndarray, radius: float, outline: np.ndarray) -> float:
    if contains(outline, centre)[0]:
        return 0.0
    return max(0.0, float(point_segment_distances(centre, *edges(outline)).min()) - radius)


def _radius(corners: np.ndarray) -> float:
    """Radius of a circle about the corners' mean that holds them all."""
    return float(np.hypot(*(corners - corners.mean(axis=0)).T).max())
