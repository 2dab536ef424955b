"""The outbox between the control loop and the network: put() never waits, losses are counted."""

from __future__ import annotations

import threading

from telemetry_messages import messages

from carbot.telemetry import codec
from carbot.telemetry.outbox import Outbox


class StalledLink:
    """A send() that blocks until released, like a zenoh put stuck on a full link."""

    def __init__(self):
        self.release = threading.Event()
        self.entered = threading.Event()
        self.sent: list[tuple[str, dict]] = []

    def __call__(self, topic: str, payload: bytes) -> None:
        self.entered.set()
        self.release.wait(10)
        self.sent.append((topic, codec.decode(topic, payload)))


def _state(step: int) -> dict:
    return {**messages()["state"], "step": step}


def test_a_stalled_link_drops_the_oldest_and_counts_them():
    link = StalledLink()
    outbox = Outbox(link, size=4)
    outbox.put("state", _state(0))
    assert link.entered.wait(5)          # the worker is now stuck inside send()
    for step in range(1, 11):            # ten more while it is stuck: room for four
        outbox.put("state", _state(step))
    assert outbox.dropped == 6
    link.release.set()
    outbox.close(timeout=5)
    assert [m["step"] for _, m in link.sent] == [0, 7, 8, 9, 10]
    assert outbox.sent == 5


def test_behind_a_stalled_link_only_the_newest_scan_waits_and_the_others_still_go():
    link = StalledLink()
    outbox = Outbox(link, size=8)
    outbox.put("state", _state(0))
    assert link.entered.wait(5)
    for seq in range(1, 21):             # twenty revolutions while the link is stuck
        outbox.put("scan", {**messages(n=10)["scan"], "seq": seq})
        if seq % 5 == 0:
            outbox.put("state", _state(seq))
    assert outbox.dropped == 19          # every scan but the newest; no state lost to them
    link.release.set()
    outbox.close(timeout=5)
    assert [(t, m.get("seq", m.get("step"))) for t, m in link.sent] == [
        ("state", 0), ("state", 5), ("state", 10), ("state", 15), ("scan", 20), ("state", 20)]


def test_a_message_that_cannot_be_encoded_is_counted_and_the_next_one_still_goes():
    sent = []
    outbox = Outbox(lambda topic, payload: sent.append(topic), size=8)
    outbox.put("state", {**_state(1), "t": float("nan")})
    outbox.put("gossip", {})
    outbox.put("control", messages()["control"])
    outbox.close(timeout=5)
    assert sent == ["control"] and outbox.dropped == 2


def test_a_send_that_raises_is_counted_not_fatal():
    calls = []

    def send(topic, payload):
        calls.append(topic)
        if len(calls) == 1:
            raise RuntimeError("session closed")

    outbox = Outbox(send, size=8)
    outbox.put("state", _state(1))
    outbox.put("state", _state(2))
    outbox.close(timeout=5)
    assert calls == ["state", "state"] and outbox.dropped == 1 and outbox.sent == 1


def test_health_carries_the_outbox_own_drop_count():
    link = StalledLink()
    outbox = Outbox(link, size=1)
    outbox.put("state", _state(0))
    assert link.entered.wait(5)
    outbox.put("state", _state(1))
    outbox.put("state", _state(2))       # drops step 1
    outbox.put("health", {k: v for k, v in messages()["health"].items() if k != "telemetry_dropped"})  # drops 2
    link.release.set()
    outbox.close(timeout=5)
    assert link.sent[-1][0] == "health" and link.sent[-1][1]["telemetry_dropped"] == 2


def test_after_close_put_is_a_silent_no_op():
    sent = []
    outbox = Outbox(lambda topic, payload: sent.append(topic), size=2)
    outbox.close(timeout=5)
    outbox.put("state", _state(1))
    assert sent == [] and outbox.dropped == 0
