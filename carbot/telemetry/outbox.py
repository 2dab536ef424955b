"""A bounded queue between the control loop and a sending thread.

`put()` only appends under a lock held for a few instructions, so the loop
never waits for encoding or the network. When the queue is full the oldest
message goes (for live monitoring the newest state matters most) and is
counted; so is any message that fails to encode or send. Of the topics in
LATEST_ONLY (the scans, one every revolution) at most one waits: a newer one
takes the place of the one still waiting, counted as dropped too. So a link
that keeps up gets every revolution, and one that does not gets fewer scans
but still every other message.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable

from carbot.telemetry import codec

log = logging.getLogger(__name__)

LATEST_ONLY = frozenset({"scan"})
Send = Callable[[str, bytes], None]  # (topic, payload); may block or raise, only the worker waits for it


class Outbox:
    def __init__(self, send: Send, size: int, *, name: str = "telemetry"):
        self._send = send
        self._queue: deque[tuple[str, dict]] = deque(maxlen=size)
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self._closed = False
        self._dropped = 0
        self._sent = 0
        self._failing: set[str] = set()  # topics whose failure was logged: log once, not at 10 Hz
        self._worker = threading.Thread(target=self._run, name=name, daemon=True)
        self._worker.start()

    @property
    def dropped(self) -> int:
        """Messages dropped so far: queue overflow, encoding and sending failures."""
        return self._dropped

    @property
    def sent(self) -> int:
        return self._sent

    def put(self, topic: str, message: dict) -> None:
        with self._lock:
            if self._closed:
                return
            if topic in LATEST_ONLY:
                waiting = next((i for i, (t, _) in enumerate(self._queue) if t == topic), None)
                if waiting is not None:
                    del self._queue[waiting]
                    self._dropped += 1
            if len(self._queue) == self._queue.maxlen:
                self._dropped += 1
            self._queue.append((topic, message))
            self._ready.set()

    def close(self, timeout: float = 1.0) -> None:
        """Stop the worker; what is still queued after `timeout` is not sent."""
        with self._lock:
            self._closed = True
            self._ready.set()
        self._worker.join(timeout)

    def _run(self) -> None:
        while True:
            self._ready.wait()
            with self._lock:
                batch = list(self._queue)
                self._queue.clear()
                self._ready.clear()
                closed = self._closed
            for topic, message in batch:
                self._deliver(topic, message)
            if closed:
                return

    def _deliver(self, topic: str, message: dict) -> None:
        if topic == "health":  # the sink knows its own losses better than the daemon can
            message = {**message, "telemetry_dropped": self._dropped}
        try:
            payload = codec.encode(topic, message)
            self._send(topic, payload)
        except Exception as exc:  # noqa: BLE001 (a bad message or a dead link must not stop the worker)
            with self._lock:  # put() counts overflows under the same lock
                self._dropped += 1
            if topic not in self._failing:
                self._failing.add(topic)
                log.warning("telemetry %s: message dropped (%s: %s); further failures of this topic are counted, "
                            "not logged", topic, type(exc).__name__, exc)
            return
        self._sent += 1
        self._failing.discard(topic)
