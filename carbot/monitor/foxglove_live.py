"""`carbot monitor --foxglove`: the swarm live to the Foxglove app, over foxglove-sdk's WebSocket server.

The car stays on zenoh; this laptop-side bridge takes every sample the
monitor receives, checks it (carbot.telemetry.valid), and logs what
carbot.telemetry.foxglove_scene makes of it (room-frame transforms, scans,
cars, walls, state changes), plus each carbot JSON topic as it came
(`carbot/<car>/<topic>`, for Foxglove's Plot and Raw Messages panels). Open
the app, "Open connection", ws://127.0.0.1:PORT, and the shipped layout
(carbot/data/foxglove-layout.json). Bound to localhost like the page.
"""

from __future__ import annotations

import json
import logging
import threading
import time

import foxglove
from foxglove import channels

from carbot.telemetry import codec
from carbot.telemetry.foxglove_scene import SwarmScene
from carbot.telemetry.schemas import SCHEMAS
from carbot.telemetry.valid import valid

log = logging.getLogger(__name__)

DEFAULT_PORT = 8766  # the app's default, 8765, is the monitor page's


class FoxgloveBridge:
    """Samples in (from zenoh's threads), Foxglove messages out to every connected app."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1"):
        self.server = foxglove.start_server(name="carbot", host=host, port=port)
        self._scene = SwarmScene()
        self._channels: dict[str, object] = {}
        self._lock = threading.Lock()  # zenoh may call from several threads; the scene is one state
        self.bad = 0

    @property
    def port(self) -> int:
        return self.server.port

    def sample(self, key: str, payload: bytes) -> None:
        parts = key.split("/")
        if len(parts) != 3 or parts[0] != "carbot" or parts[2] not in codec.TOPICS:
            return
        car, topic = parts[1], parts[2]
        try:
            message = valid(topic, payload)
        except ValueError:
            self.bad += 1  # the monitor's Fleet logs and counts the same message: once is enough
            return
        now = time.time_ns()
        with self._lock:
            if topic != "scan":  # its points go out on /lidar
                self._channel(key, json_topic=topic).log(message, log_time=now)
            for channel, drawn in self._scene.update(car, topic, message, now):
                self._channel(channel, drawn=drawn).log(drawn, log_time=now)

    def _channel(self, topic: str, *, json_topic: str | None = None, drawn: object = None):
        channel = self._channels.get(topic)
        if channel is None:
            if json_topic is not None:
                schema = foxglove.Schema(name=f"carbot.{json_topic}", encoding="jsonschema",
                                         data=json.dumps(SCHEMAS[json_topic]).encode())
                channel = foxglove.Channel(topic, schema=schema, message_encoding="json")
            else:  # foxglove.channels.<Message>Channel: the typed channel of Foxglove's own schema
                channel = getattr(channels, f"{type(drawn).__name__}Channel")(topic)
            self._channels[topic] = channel
        return channel

    def close(self) -> None:
        self.server.stop()
