"""The small interfaces the service depends on, and the adapter that puts the blocking drive behind one.

The real lidar driver (`carbot.drivers.lidar.Lidar`) is already asynchronous
and fits `ScanPort` as it is; the pigpio drive blocks, so `ThreadedDrive`
runs its calls in a thread. The in-process fakes (`carbot.sim.car`) fit
the same ports. The telemetry port is `carbot.telemetry.TelemetrySink`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Protocol

from carbot.drivers.drive import Drive, DriveState
from carbot.sensors import Scan


class ScanPort(Protocol):
    state: str                 # "ok", "recovering" or "lost"
    latest: Scan | None
    discarded: dict[str, int]  # samples dropped and revolutions rejected so far, by why
    # called on the loop with every revolution as it comes (telemetry publishes each); must not block or raise
    listeners: list[Callable[[Scan], None]]

    def start(self) -> None: ...
    async def close(self) -> None: ...
    async def next_scan(self, *, started_after: float | None = None) -> Scan: ...
    async def wait_state(self, *states: str) -> str: ...


class DrivePort(Protocol):
    state: DriveState
    reason: str

    async def start(self) -> None: ...
    async def steer(self, angle: float) -> None: ...
    async def set_speed(self, speed: float) -> None: ...
    async def drive_step(self, angle: float, speed: float, duration: float) -> None: ...
    async def stop(self) -> None: ...
    async def close(self) -> None: ...


class ThreadedDrive:
    """A blocking `Drive` (the pigpio adapter) as a DrivePort: each call in a worker thread."""

    def __init__(self, drive: Drive):
        self.drive = drive

    @property
    def state(self) -> DriveState:
        return self.drive.state

    @property
    def reason(self) -> str:
        return getattr(self.drive, "reason", "")

    async def start(self) -> None:
        await asyncio.to_thread(self.drive.start)

    async def steer(self, angle: float) -> None:
        await asyncio.to_thread(self.drive.steer, angle)

    async def set_speed(self, speed: float) -> None:
        await asyncio.to_thread(self.drive.set_speed, speed)

    async def drive_step(self, angle: float, speed: float, duration: float) -> None:
        await asyncio.to_thread(self.drive.drive_step, angle, speed, duration)

    async def stop(self) -> None:
        await asyncio.to_thread(self.drive.stop)

    async def close(self) -> None:
        await asyncio.to_thread(self.drive.close)
