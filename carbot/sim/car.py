"""In-process stand-ins for the lidar and the drive, coupled through one simulated room.

The dry run and the swarm plug these into the same ports as the real
drivers. `SimWorld` moves every car by the bicycle model under its current
command; `SimLidar` hands out revolutions of the A1M8 model converted by the
real driver's own `to_scan`; `SimDrive` behaves like the pigpio drive as the
service sees it: it arms, runs bounded steps, goes neutral by itself when a
step or the deadman time is over. Time is the event loop's, so the same code
runs in real time or on the simulated clock of `virtual_time`.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from carbot.drive_config import DriveConfig
from carbot.drivers.drive import DriveState, DriveUnavailable
from carbot.kinematics.bicycle import Bicycle, BicycleConfig, CarState
from carbot.sensors import LidarConfig, Scan, clean, to_scan
from carbot.world import A1M8, Scene

BLIND_RESOLUTION_S = 1e-6  # s: the end of a blind spell closer than this has come


def _now() -> float:
    return asyncio.get_running_loop().time()


@dataclass
class _Car:
    state: CarState
    steering: float = 0.0
    speed: float = 0.0          # commanded (m/s); the car's own speed lags behind it
    until: float = math.inf     # when the command goes back to neutral by itself
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t, x, y, yaw)


class SimWorld:
    """The scene's cars under their commands, integrated up to the loop's time on demand."""

    def __init__(self, scene: Scene, vehicle: BicycleConfig | None = None):
        self.scene = scene
        self.bicycle = Bicycle(vehicle)
        self._cars = {name: _Car(CarState(*scene.pose(name), 0.0)) for name in scene.car_names}
        self._time: float | None = None

    def trajectory(self, car: str) -> list[tuple[float, float, float, float]]:
        return self._cars[car].trajectory

    def command(self, car: str, *, steering: float | None = None, speed: float | None = None,
                duration: float = math.inf) -> None:
        """From now on drive `car` at this steering and speed (None: unchanged) for `duration`,
        then at neutral."""
        self.advance()
        c = self._cars[car]
        if steering is not None:
            c.steering = self.bicycle.clamp(steering)
        if speed is not None:
            c.speed = speed
        c.until = _now() + duration

    def place(self, car: str, pose: tuple[float, float, float]) -> None:
        """Put `car` somewhere else, at rest (a person carrying it)."""
        self.advance()
        c = self._cars[car]
        c.state, c.speed, c.until = CarState(*pose, 0.0), 0.0, math.inf
        self.scene.set_pose(car, pose)

    def state(self, car: str) -> CarState:
        self.advance()
        return self._cars[car].state

    def advance(self) -> None:
        now = _now()
        if self._time is None:
            self._time = now
        if now <= self._time:
            return
        max_speed = self.bicycle.config.max_speed
        for name, c in self._cars.items():
            t = self._time
            if c.until < now:  # the command ran out part-way: drive up to then, then at neutral
                c.state = self.bicycle.drive(c.state, c.steering, c.speed / max_speed, max(0.0, c.until - t))
                t, c.speed, c.until = max(t, c.until), 0.0, math.inf
            c.state = self.bicycle.drive(c.state, c.steering, c.speed / max_speed, now - t)
            self.scene.set_pose(name, c.state.pose)
            c.trajectory.append((now, c.state.x, c.state.y, c.state.yaw))
        self.scene.walk(now - self._time)
        self._time = now


class SimLidar:
    """The lidar port over the A1M8 model: one revolution after another, looking from `car`."""

    def __init__(self, world: SimWorld, car: str, config: LidarConfig, seed: int = 0):
        self.world, self.car, self.config = world, car, config
        self.sensor = A1M8()
        self.state = "recovering"
        self.latest: Scan | None = None
        self.listeners: list[Callable[[Scan], None]] = []  # every revolution (ScanPort)
        self.faults: list[str] = []
        self.discarded: dict[str, int] = {}
        self._rng = np.random.default_rng(seed)
        self._seq = 0
        self._taken = 0
        self._changed: asyncio.Event | None = None
        self._task: asyncio.Task | None = None
        self._blind_until = 0.0

    def start(self) -> None:
        self._changed = asyncio.Event()
        self._task = asyncio.get_running_loop().create_task(self._spin())

    async def close(self) -> None:
        if self._task:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def unplug(self, seconds: float) -> None:
        """No revolutions for `seconds` (a pulled cable, a stalled motor)."""
        self._blind_until = _now() + seconds

    async def next_scan(self, *, started_after: float | None = None) -> Scan:
        while True:
            scan = self.latest
            if scan and scan.seq > self._taken and (started_after is None or scan.start >= started_after):
                self._taken = scan.seq
                return scan
            await self._wait()

    async def wait_state(self, *states: str) -> str:
        while self.state not in states:
            await self._wait()
        return self.state

    async def _wait(self) -> None:
        await self._changed.wait()

    def _notify(self) -> None:
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    def _set_state(self, state: str) -> None:
        if state != self.state:
            self.state = state
            self._notify()

    async def _spin(self) -> None:
        while True:
            # Within a microsecond of its end the blind spell is over: a shorter sleep is below the
            # loop's clock resolution, returns at once, and the simulated clock would never move on.
            if self._blind_until - _now() > BLIND_RESOLUTION_S:  # as the driver: a fault at once, lost after lost_s
                self._set_state("recovering")
                await asyncio.sleep(min(self.config.lost_s, self._blind_until - _now()))
                if self._blind_until - _now() > BLIND_RESOLUTION_S:
                    self._set_state("lost")
                    await asyncio.sleep(self._blind_until - _now())
                continue
            self.world.advance()
            start = _now()
            raw = self.sensor.revolution(self.world.scene, self.car, self._rng)
            await asyncio.sleep(raw.duration_s)
            nodes = list(zip(raw.quality.tolist(), raw.angle_deg.tolist(), raw.distance_mm.tolist()))
            revolution = clean(nodes, None, self.config)  # as the driver would, but for the next start flag
            if isinstance(revolution, str):
                why = f"revolution rejected: {revolution}"
                self.discarded[why] = self.discarded.get(why, 0) + 1
                continue
            self._seq += 1
            self.latest = to_scan(self._seq, start, _now(), revolution, self.config)
            self.state = "ok"
            self._notify()
            for listener in self.listeners:
                listener(self.latest)


class SimDrive:
    """The drive port over a car of the SimWorld, with the pigpio drive's timing as the service sees it."""

    def __init__(self, world: SimWorld, car: str, config: DriveConfig):
        self.world, self.car, self.config = world, car, config
        self.state = DriveState.DISCONNECTED
        self.reason = ""
        self.lost = False  # set by tests: pigpiod is down
        self._interrupt = asyncio.Event()

    async def start(self) -> None:
        self._check()
        self.state = DriveState.ARMING
        await asyncio.sleep(self.config.throttle.arm_s)
        self.state = DriveState.READY

    async def steer(self, angle: float) -> None:
        self._check()
        self.world.command(self.car, steering=self._angle(angle), duration=self.config.deadman_s)

    async def set_speed(self, speed: float) -> None:
        self._check()
        self.world.command(self.car, speed=self._speed(speed), duration=self.config.deadman_s)
        self.state = DriveState.MOVING

    async def drive_step(self, angle: float, speed: float, duration: float) -> None:
        self._check()
        self._interrupt.clear()
        self.world.command(self.car, steering=self._angle(angle), speed=self._speed(speed), duration=duration)
        self.state = DriveState.MOVING
        try:
            async with asyncio.timeout(duration):
                await self._interrupt.wait()
        except TimeoutError:
            pass
        finally:
            self._neutral()

    async def stop(self) -> None:
        self._interrupt.set()
        self._neutral()

    async def close(self) -> None:
        await self.stop()
        self.state = DriveState.CLOSED

    def _neutral(self) -> None:
        self.world.command(self.car, speed=0.0)
        if self.state == DriveState.MOVING:
            self.state = DriveState.READY

    def _check(self) -> None:
        if self.state == DriveState.CLOSED:
            raise DriveUnavailable("the drive is closed")
        if self.lost:
            self.state, self.reason = DriveState.PIGPIO_LOST, "pigpiod does not answer"
            self._neutral()
            raise DriveUnavailable(f"pigpio_lost: {self.reason}")
        if self.state == DriveState.PIGPIO_LOST:
            self.state = DriveState.READY  # reconnected

    def _angle(self, angle: float) -> float:
        limit = self.config.steering.max_angle
        return 0.0 if math.isnan(angle) else min(max(angle, -limit), limit)

    def _speed(self, speed: float) -> float:
        """The speeds the calibrated ESC can give; reverse only where the calibration allows it."""
        table = [s for _, s in self.config.throttle.speed_table] + [0.0]
        lowest = min(table) if self.config.throttle.reverse != "disabled" else 0.0
        return 0.0 if math.isnan(speed) else min(max(speed, lowest), max(table))
