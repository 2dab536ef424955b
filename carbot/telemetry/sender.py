"""Encode a message and hand it to the transport at once, on the caller's thread; count what is lost.

The daemon publishes from its asyncio loop, and this runs there, so no thread
of ours competes with the control loop for the GIL: a sending thread did, and
every time it woke in the middle of a cycle's perception the loop had to hand
the GIL over and wait to get it back (on a loaded CPU, a scheduler slice each
time). What publishing costs the loop instead is the encoding (tens of µs)
and zenoh's put, which releases the GIL and, with congestion control DROP and
no wait before dropping (session.open_session), does not wait for the link.
A message that fails to encode or to send is dropped and counted, never raised.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from carbot.telemetry import codec

log = logging.getLogger(__name__)

Send = Callable[[str, bytes], None]  # (topic, payload); must not block; may raise


class Sender:
    def __init__(self, send: Send):
        self._send = send
        self._closed = False
        self.dropped = 0  # messages that failed to encode or to send
        self.sent = 0
        self._failing: set[str] = set()  # topics whose failure was logged: log once, not at 10 Hz

    def publish(self, topic: str, message: dict) -> None:
        if self._closed:
            return
        if topic == "health":  # the sender knows its own losses better than the daemon can
            message = {**message, "telemetry_dropped": self.dropped}
        try:
            self._send(topic, codec.encode(topic, message))
        except Exception as exc:  # noqa: BLE001 (a bad message or a dead link must not reach the control loop)
            self.dropped += 1
            if topic not in self._failing:
                self._failing.add(topic)
                log.warning("telemetry %s: message dropped (%s: %s); further failures of this topic are counted, "
                            "not logged", topic, type(exc).__name__, exc)
            return
        self.sent += 1
        self._failing.discard(topic)

    def close(self) -> None:
        """From now on publish() does nothing (the transport is about to close)."""
        self._closed = True
