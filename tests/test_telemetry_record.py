"""`carbot record`: telemetry into MCAP with JSON Schemas, and the swarm in Foxglove's schemas beside it."""

from __future__ import annotations

import argparse
import threading

import numpy as np
from mcap.reader import make_reader
from recordings import read
from telemetry_messages import messages
from zenoh_helpers import free_endpoint, loopback

from carbot.telemetry import codec, open_telemetry, record


def _decoded(topic: str) -> dict:
    return codec.decode(topic, codec.encode(topic, messages()[topic]))


def test_recorder_writes_every_topic_with_its_schema_and_skips_garbage(tmp_path):
    path = tmp_path / "run.mcap"
    with open(path, "wb") as out:
        recorder = record.Recorder(out)
        for i, topic in enumerate(codec.TOPICS):
            recorder.add(f"carbot/car1/{topic}", codec.encode(topic, messages()[topic]), 1000 + i, 2**32 + 7)
        recorder.add("carbot/car1/scan", b"not a scan", 2000)
        recorder.add("carbot/car1/view", codec.encode("view", {**messages()["view"], "costs": [float("inf")]}), 2000)
        recorder.add("carbot/car1/cmd/stop", b"", 2001)
        recorder.finish()
    assert recorder.skipped == 2
    seen = read(path)
    assert set(seen) == {f"carbot/car1/{t}" for t in codec.TOPICS} | {"/tf", "/lidar", "/swarm", "/room", "/log"}
    assert {seen[c][0] for c in ("/tf", "/lidar", "/swarm", "/room", "/log")} == {
        "foxglove.FrameTransform", "foxglove.PointCloud", "foxglove.SceneUpdate", "foxglove.Log"}
    with open(path, "rb") as f:
        assert {message.sequence for _, channel, message in make_reader(f).iter_messages()
                if channel.topic.startswith("carbot/")} == {7}  # low 32 bits


def test_a_message_that_decodes_but_breaks_its_schema_is_skipped_not_drawn(tmp_path):
    with open(tmp_path / "bad.mcap", "wb") as out:
        recorder = record.Recorder(out)
        recorder.add("carbot/car1/pose", codec.encode("pose", {**messages()["pose"], "x": "east"}), 1000)
        recorder.add("carbot/car1/perception", codec.encode("perception", {"status": "ok"}), 1001)
        recorder.finish()
    assert recorder.skipped == 2 and recorder.written == 0


def test_record_from_a_live_car(tmp_path, capsys):
    endpoint = free_endpoint()
    sink = open_telemetry(loopback(listen=[endpoint]), "car1", None)
    stop = threading.Event()

    def drive():
        step = 0
        while not stop.wait(0.05):
            step += 1
            sink.publish("state", {**messages()["state"], "step": step})
            sink.publish("scan", messages()["scan"])

    publisher = threading.Thread(target=drive)
    publisher.start()
    parser = argparse.ArgumentParser()
    record.register(parser.add_subparsers())
    path = tmp_path / "live.mcap"
    args = parser.parse_args(["record", str(path), "--duration", "1.5", "--connect", endpoint, "--no-multicast"])
    try:
        assert args.run(args) == 0
    finally:
        stop.set()
        publisher.join()
        sink.close()
    seen = read(path)
    steps = [m["step"] for m in seen["carbot/car1/state"][1]]
    assert len(steps) >= 5 and steps == sorted(steps)
    np.testing.assert_allclose(seen["carbot/car1/scan"][1][0]["distance"], messages()["scan"]["distance"], rtol=1e-6)
    assert len(seen["/lidar"][1]) == len(seen["carbot/car1/scan"][1])
    assert len(seen["/log"][1]) == len(seen["carbot/car1/state"][1])
    assert "messages on 4 channels" in capsys.readouterr().out
