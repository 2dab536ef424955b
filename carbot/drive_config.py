"""The steering servo's and the ESC's settings, and pigpiod's: what the daemon's core needs of the drive,
with no third-party import (the pigpio adapter is `carbot.drivers.servos`)."""

from __future__ import annotations

from dataclasses import dataclass

from carbot.config import InvalidSetting, setting
from carbot.drivers.calibration import SteeringCalibration, ThrottleCalibration


@dataclass(frozen=True)
class DriveConfig:
    host: str | None = setting(None, doc="pigpiod host (default: PIGPIO_ADDR, else localhost)")
    port: int | None = setting(None, minimum=1, maximum=65535, doc="pigpiod port (default: PIGPIO_PORT, else 8888)")
    steering: SteeringCalibration = setting(default_factory=SteeringCalibration, doc="steering servo")
    throttle: ThrottleCalibration = setting(default_factory=ThrottleCalibration, doc="ESC")
    deadman_s: float = setting(0.25, above=0.0, maximum=2.0,
                               doc="pigpiod puts the throttle to neutral if carbot is silent this long")
    tick_s: float = setting(0.01, minimum=0.01, maximum=0.1,
                            doc="the motion script's tick (MILS): how late past its deadline it may go neutral")
    refresh_s: float = setting(0.05, minimum=0.01,
                               doc="how often a running step refreshes the deadman and slews")
    call_timeout_s: float = setting(0.25, above=0.0, maximum=5.0, doc="longest wait for one pigpiod reply")
    connect_timeout_s: float = setting(1.0, above=0.0, maximum=10.0, doc="longest wait to connect to pigpiod")
    off_after_neutral_s: float = setting(0.05, minimum=0.0, maximum=1.0,
                                         doc="on close: neutral held this long before pulses go off")
    reconnect_min_s: float = setting(0.2, above=0.0, maximum=60.0,
                                     doc="first wait before reconnecting to a lost pigpiod")
    reconnect_max_s: float = setting(5.0, above=0.0, maximum=60.0, doc="longest wait between reconnection attempts")
    restart_frozen: tuple[str, ...] = setting(
        ("systemctl", "--no-block", "--no-ask-password", "restart", "pigpiod.service"),
        doc="command run when pigpiod stops answering: its exit stops the pulses it left on (docs/drive.md); "
            "[] for none")

    def __post_init__(self) -> None:
        if self.throttle.gpio == self.steering.gpio:
            raise InvalidSetting("throttle.gpio", f"GPIO {self.throttle.gpio} is the steering servo's too "
                                                  "(steering.gpio): the ESC and the servo need a pin each")
        if self.refresh_s * 2 > self.deadman_s:
            raise ValueError("refresh_s must be at most half of deadman_s, or steps would stop themselves")
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ValueError("reconnect_max_s must not be below reconnect_min_s")
