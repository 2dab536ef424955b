"""Real zenoh sessions on loopback for tests: explicit endpoints, no multicast, nothing leaks to the network."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable

import zenoh

from carbot.config import load
from carbot.telemetry import TelemetryConfig
from carbot.telemetry.session import sequence_of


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


class Inbox:
    """A monitor-side subscriber on carbot/** that keeps (key, encoding, payload)."""

    def __init__(self, session):
        self.samples: list[tuple[str, str, bytes]] = []
        self.sequences: dict[str, list[int | None]] = {}
        self._lock = threading.Lock()
        # REMOTE: a session's own puts (the intruder's commands) are not what it managed to read
        self._sub = session.declare_subscriber("carbot/**", self._on, allowed_origin=zenoh.Locality.REMOTE)

    def _on(self, sample) -> None:
        with self._lock:
            self.samples.append((str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()))
            self.sequences.setdefault(str(sample.key_expr), []).append(sequence_of(sample))

    def keys(self) -> set[str]:
        with self._lock:
            return {key for key, _, _ in self.samples}
