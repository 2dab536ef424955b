"""`carbot monitor --foxglove`: the bridge serves what the cars publish to a Foxglove client, in Foxglove's schemas."""

from __future__ import annotations

import json

import pytest
from telemetry_messages import messages
from websockets.sync.client import connect

from carbot.monitor.foxglove_live import FoxgloveBridge
from carbot.telemetry import codec


@pytest.fixture
def bridge():
    served = FoxgloveBridge(port=0)
    yield served
    served.close()


def _advertised(port: int, want: set[str]) -> dict[str, str]:
    """topic -> schema name, as the server advertises its channels to a client that connects."""
    found: dict[str, str] = {}
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                 open_timeout=10) as ws:
        while not want <= set(found):
            frame = ws.recv(timeout=10)
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get("op") == "advertise":
                    found.update({c["topic"]: c["schemaName"] for c in message["channels"]})
    return found


def test_a_car_s_telemetry_is_served_in_foxglove_s_schemas_and_garbage_is_dropped(bridge):
    for topic in ("state", "perception", "pose", "scan", "view"):
        bridge.sample(f"carbot/car1/{topic}", codec.encode(topic, messages()[topic]))
    bridge.sample("carbot/car1/pose", b'{"v": 1, "known": true}')  # decodes, breaks the schema
    bridge.sample("carbot/car1/scan", b"not a scan")
    bridge.sample("carbot/car1/cmd/stop", b"")                    # not telemetry: ignored
    assert bridge.bad == 2
    served = _advertised(bridge.port, {"/tf", "/lidar", "/swarm", "/room", "/log", "carbot/car1/pose"})
    assert served["/tf"] == "foxglove.FrameTransform" and served["/lidar"] == "foxglove.PointCloud"
    assert served["/swarm"] == served["/room"] == "foxglove.SceneUpdate" and served["/log"] == "foxglove.Log"
    assert served["carbot/car1/pose"] == "carbot.pose" and "carbot/car1/scan" not in served
