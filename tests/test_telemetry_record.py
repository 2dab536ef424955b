"""`carbot record`: telemetry into MCAP with JSON Schemas, scans also as foxglove.LaserScan."""

from __future__ import annotations

import argparse
import json
import math
import threading

import jsonschema
import numpy as np
from mcap.reader import make_reader
from telemetry_messages import messages
from zenoh_helpers import free_endpoint, loopback

from carbot.telemetry import codec, open_telemetry, record
from carbot.telemetry.schemas import LASER_SCAN


def _decoded(topic: str) -> dict:
    return codec.decode(topic, codec.encode(topic, messages()[topic]))


def test_laser_scan_keeps_the_nearest_return_of_each_sector():
    scan = {**_decoded("scan"), "angle": [0.001, 0.002, -math.pi, 3.1415], "distance": [2.0, 1.5, 4.0, 3.0],
            "quality": [10, 20, 30, 40]}
    out = record.laser_scan(scan, "car1/lidar", 12_250_000_000, bins=8)
    jsonschema.validate(out, LASER_SCAN)
    assert out["ranges"] == [4.0, 0, 0, 0, 1.5, 0, 0, 3.0]   # sector 4 starts at 0 rad; the -pi and ~pi ends
    assert out["intensities"][4] == 20
    assert out["timestamp"] == {"sec": 12, "nsec": 250_000_000}
    step = (out["end_angle"] - out["start_angle"]) / 7
    assert math.isclose(step, 2 * math.pi / 8) and math.isclose(out["start_angle"], -math.pi + math.pi / 8)


def test_laser_scan_of_an_empty_scan_is_all_zero():
    out = record.laser_scan({**_decoded("scan"), "angle": [], "distance": [], "quality": []}, "f", 0, bins=4)
    assert out["ranges"] == [0.0] * 4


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
    seen = _read(path)
    assert set(seen) == {f"carbot/car1/{t}" for t in codec.TOPICS} | {"carbot/car1/laserscan"}
    assert seen["carbot/car1/laserscan"][0] == "foxglove.LaserScan"
    with open(path, "rb") as f:
        assert {message.sequence for _, _, message in make_reader(f).iter_messages()} == {7}  # low 32 bits


def _read(path) -> dict[str, tuple[str, list[dict]]]:
    """channel -> (schema name, messages), each channel's first message checked against the schema in the file.

    (Only the first: jsonschema takes milliseconds per scan, and every one is alike.)
    """
    seen: dict[str, tuple[str, list[dict]]] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            data = json.loads(message.data)
            if channel.topic not in seen:
                jsonschema.validate(data, json.loads(schema.data))
            seen.setdefault(channel.topic, (schema.name, []))[1].append(data)
    return seen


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
    seen = _read(path)
    steps = [m["step"] for m in seen["carbot/car1/state"][1]]
    assert len(steps) >= 5 and steps == sorted(steps)
    np.testing.assert_allclose(seen["carbot/car1/scan"][1][0]["distance"], messages()["scan"]["distance"], rtol=1e-6)
    assert len(seen["carbot/car1/laserscan"][1]) == len(seen["carbot/car1/scan"][1])
    assert "messages on 3 channels" in capsys.readouterr().out
