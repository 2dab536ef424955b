"""The swarm as Foxglove messages: transforms with every pose, real returns only, state changes as logs."""

from __future__ import annotations

import math

import numpy as np
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from telemetry_messages import messages

from carbot.telemetry import codec
from carbot.telemetry.foxglove_scene import SwarmScene


def _decoded(topic: str, **changes) -> dict:
    return codec.decode(topic, codec.encode(topic, {**messages()[topic], **changes}))


def _plain(message):
    """A Foxglove message as the plain mcap reader's protobuf decoder gives it back."""
    schema = type(message).get_schema()
    record = Schema(id=1, name=schema.name, encoding=schema.encoding, data=schema.data)
    return DecoderFactory().decoder_for("protobuf", record)(message.encode())


def test_a_scan_becomes_a_cloud_of_its_real_returns_only():
    scan = _decoded("scan", angle=[0.0, 1.0, 2.0, 3.0], distance=[1.0, 0.0, float("nan"), 2.0], quality=[9, 0, 0, 7])
    [(topic, cloud)] = SwarmScene().update("car1", "scan", scan, 5_000_000_123)
    cloud = _plain(cloud)
    assert topic == "/lidar" and cloud.frame_id == "car1/lidar" and cloud.point_stride == 16
    assert (cloud.timestamp.seconds, cloud.timestamp.nanos) == (5, 123)
    points = np.frombuffer(cloud.data, dtype="<f4").reshape(-1, 4)
    np.testing.assert_allclose(points, [[1.0, 0.0, 0.0, 9.0], [2 * math.cos(3.0), 2 * math.sin(3.0), 0.0, 7.0]],
                               rtol=1e-6, atol=1e-6)


def test_a_known_pose_gives_the_car_its_frame_in_the_room_and_draws_it():
    scene = SwarmScene()
    scene.update("car1", "perception", _decoded("perception"), 1)
    out = dict((topic, m) for topic, m in scene.update("car1", "pose", _decoded("pose"), 2) if topic != "/tf")
    transforms = [_plain(m) for topic, m in scene.update("car1", "pose", _decoded("pose"), 3) if topic == "/tf"]
    assert {"/swarm"} <= set(out)
    assert [(t.parent_frame_id, t.child_frame_id) for t in transforms] == [("room", "car1"), ("car1", "car1/lidar")]
    room = transforms[0]
    assert (room.translation.x, room.translation.y) == (-2.5, -1.0)
    assert math.isclose(2 * math.atan2(room.rotation.z, room.rotation.w), 0.25)
    [car] = _plain(out["/swarm"]).entities
    assert car.id == "car/car1" and car.frame_id == "room" and len(car.cubes) == 1 + 2  # itself, two neighbours


def test_an_unknown_pose_draws_nothing_and_states_become_logs():
    scene = SwarmScene()
    assert scene.update("car1", "pose", _decoded("pose", known=False, x=None, y=None, heading=None), 1) == []
    [(topic, log)] = scene.update("car1", "state", _decoded("state"), 2)
    assert topic == "/log" and _plain(log).message == "car1: moving (step 3 of the plan)"
    assert scene.update("car1", "state", _decoded("state", state="scanning"), 3) == []  # every scan: not news


def test_the_walls_are_placed_from_the_pose_and_the_distances_seen():
    scene = SwarmScene()
    scene.update("car1", "perception", _decoded("perception"), 1)  # north 2.5 m, east 2.0 m away
    scene.update("car1", "pose", _decoded("pose"), 2)              # at (-2.5, -1.0)
    assert math.isclose(scene._room["north"], 1.5) and math.isclose(scene._room["east"], -0.5)
