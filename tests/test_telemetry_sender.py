"""The sender between the control loop and the network: a message that fails is counted, never raised."""

from __future__ import annotations

from telemetry_messages import messages

from carbot.telemetry import codec
from carbot.telemetry.sender import Sender


def _state(step: int) -> dict:
    return {**messages()["state"], "step": step}


def test_every_message_is_encoded_and_handed_over_in_order_before_publish_returns():
    sent = []
    sender = Sender(lambda topic, payload: sent.append((topic, codec.decode(topic, payload))))
    for step in range(3):
        sender.publish("state", _state(step))
        assert len(sent) == step + 1  # no queue: nothing waits for a later moment (or another thread)
    sender.publish("scan", messages()["scan"])
    assert [m.get("step", "scan") for _, m in sent] == [0, 1, 2, "scan"]
    assert sender.sent == 4 and sender.dropped == 0


def test_a_message_that_cannot_be_encoded_is_counted_and_the_next_one_still_goes():
    sent = []
    sender = Sender(lambda topic, payload: sent.append(topic))
    sender.publish("state", {**_state(1), "t": float("nan")})
    sender.publish("gossip", {})
    sender.publish("control", messages()["control"])
    assert sent == ["control"] and sender.dropped == 2


def test_a_send_that_raises_is_counted_not_fatal():
    calls = []

    def send(topic, payload):
        calls.append(topic)
        if len(calls) == 1:
            raise RuntimeError("session closed")

    sender = Sender(send)
    sender.publish("state", _state(1))
    sender.publish("state", _state(2))
    assert calls == ["state", "state"] and sender.dropped == 1 and sender.sent == 1


def test_health_carries_the_sender_own_drop_count():
    sent = []
    sender = Sender(lambda topic, payload: sent.append((topic, codec.decode(topic, payload))))
    sender.publish("state", {**_state(1), "t": float("inf")})  # refused: JSON has no infinity
    sender.publish("health", {k: v for k, v in messages()["health"].items() if k != "telemetry_dropped"})
    assert sent[-1][0] == "health" and sent[-1][1]["telemetry_dropped"] == 1


def test_after_close_publish_is_a_silent_no_op():
    sent = []
    sender = Sender(lambda topic, payload: sent.append(topic))
    sender.close()
    sender.publish("state", _state(1))
    assert sent == [] and sender.dropped == 0
