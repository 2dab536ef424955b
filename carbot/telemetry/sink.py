"""The daemon's telemetry port: `publish(topic, message)` and `close()`, and the factory.

    sink = open_telemetry(config.telemetry, car="car1", on_command=handler)
    sink.publish("state", {"state": "scanning", "reason": "", "step": 3, "t": time.time()})
    sink.close()

`publish` is called from the asyncio loop thread and never blocks or raises;
it takes ownership of the message (do not change it or its arrays afterwards:
it is encoded later, on the sender's thread). Topics and message shapes:
docs/telemetry.md. The "health" message's `telemetry_dropped` is filled in by
the sink itself. zenoh is imported only when telemetry is enabled.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from carbot.telemetry.commands import Command
from carbot.telemetry.config import TelemetryConfig


class TelemetrySink(Protocol):
    enabled: bool  # False: publish drops everything, so callers need not build their messages

    # called from the asyncio loop thread; must never block, never raise
    def publish(self, topic: str, message: dict) -> None: ...
    def close(self) -> None: ...


class NullTelemetry:
    """Telemetry off."""

    enabled = False

    def publish(self, topic: str, message: dict) -> None:
        pass

    def close(self) -> None:
        pass


def open_telemetry(config: TelemetryConfig, car: str, on_command: Callable[[Command], None] | None,
                   source: str = "<config>") -> TelemetrySink:
    """The sink the config asks for. on_command runs on zenoh's thread, with validated commands only.

    UserError (zenoh missing, a bad car name, a config zenoh refuses), naming `source`.
    """
    if not config.enabled:
        return NullTelemetry()
    from carbot.telemetry.publisher import ZenohTelemetry
    from carbot.telemetry.session import check_car_name

    return ZenohTelemetry(config, check_car_name(car), on_command, source)
