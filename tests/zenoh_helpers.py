"""Real zenoh sessions on loopback for tests: explicit endpoints, no multicast, nothing leaks to the network."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable

from carbot.config import load
from carbot.telemetry import TelemetryConfig


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def loopback(listen: list[str] = (), connect: list[str] = (), **more) -> TelemetryConfig:
    return load(TelemetryConfig, {"enabled": True, "multicast": False, "listen": list(listen),
                                  "connect": list(connect), **more})


def wait_until(condition: Callable[[], bool], timeout: float = 5.0, poll: Callable[[], None] = lambda: None) -> bool:
    """True once condition() holds; poll() runs between checks (e.g. publish again until a subscriber sees it)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        poll()
        time.sleep(0.02)
    return bool(condition())
