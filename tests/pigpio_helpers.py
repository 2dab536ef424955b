"""Shared by the servo tests: a fake pigpiod and a drive config pointing at it."""

from __future__ import annotations

import pigpio

from carbot.config import load
from carbot.drive_config import DriveConfig

STEER_GPIO, ESC_GPIO = 17, 18
NEUTRAL = 1500


def drive_config(port: int, **overrides) -> DriveConfig:
    """The defaults, on the fake's port, with a short arming time so tests stay fast, and no restart of
    a frozen pigpiod (the default would ask this machine's systemd to restart its pigpiod)."""
    data = {"port": port, "throttle": {"arm_s": 0.05}, "restart_frozen": []}
    for key, value in overrides.items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return load(DriveConfig, data)


def client(port: int) -> pigpio.pi:
    pi = pigpio.pi("127.0.0.1", port, show_errors=False)
    assert pi.connected
    return pi
