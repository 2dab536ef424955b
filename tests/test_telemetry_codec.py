"""The wire encoding: every topic round-trips and decodes to a message valid against its JSON Schema."""

from __future__ import annotations

import struct

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from telemetry_messages import messages

from carbot.telemetry import codec
from carbot.telemetry.schemas import SCHEMAS

FINITE32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("topic", codec.TOPICS)
def test_every_topic_decodes_to_a_valid_message(topic):
    message = messages()[topic]
    decoded = codec.decode(topic, codec.encode(topic, message))
    jsonschema.validate(decoded, SCHEMAS[topic])
    assert decoded["v"] == codec.VERSION


def test_schemas_are_valid_json_schemas():
    for schema in SCHEMAS.values():
        jsonschema.Draft202012Validator.check_schema(schema)


def test_schema_refuses_a_message_with_a_key_missing_or_unknown():
    state = codec.decode("state", codec.encode("state", messages()["state"]))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({k: v for k, v in state.items() if k != "step"}, SCHEMAS["state"])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**state, "colour": "red"}, SCHEMAS["state"])


def test_a_pose_that_says_known_must_have_a_position_and_a_heading():
    pose = codec.decode("pose", codec.encode("pose", messages()["pose"]))
    jsonschema.validate({**pose, "known": False, "x": None, "y": None, "heading": None}, SCHEMAS["pose"])
    for field in ("x", "y", "heading"):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate({**pose, field: None}, SCHEMAS["pose"])


def test_scan_is_compact_binary():
    payload = codec.encode("scan", messages(n=400)["scan"])
    assert len(payload) == 4 + 28 + 400 * 9  # header, seq/start/end/n, float32 angle and distance, uint8 quality


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 2000), seq=st.integers(0, 2**64 - 1), start=st.floats(0, 4e9), data=st.data())
def test_scan_round_trips_within_float32(n, seq, start, data):
    angle = data.draw(hnp.arrays(np.float64, n, elements=st.floats(-np.pi, np.pi)))
    distance = data.draw(hnp.arrays(np.float64, n, elements=st.floats(0.0, 20.0)))
    quality = data.draw(hnp.arrays(np.int64, n, elements=st.integers(0, 255)))
    scan = {"seq": seq, "start": start, "end": start + 0.2, "angle": angle, "distance": distance, "quality": quality}
    out = codec.decode("scan", codec.encode("scan", scan))
    assert (out["seq"], out["start"], out["end"]) == (seq, start, start + 0.2)
    np.testing.assert_array_equal(out["angle"], angle.astype(np.float32))
    # half a float32 ulp; below 1.2e-38 float32 underflows
    np.testing.assert_allclose(out["distance"], distance, rtol=2**-24, atol=1.2e-38)
    assert out["quality"] == quality.tolist()


@settings(max_examples=40, deadline=None)
@given(psi=hnp.arrays(np.float32, st.integers(1, 512), elements=FINITE32),
       costs=st.lists(FINITE32, max_size=20), index=st.integers(-1, 2**31 - 1), cost=st.floats(allow_nan=False))
def test_view_round_trips_exactly_in_float32(psi, costs, index, cost):
    view = {"psi": psi, "target": psi[::-1], "target_index": index, "cost": cost, "costs": costs}
    out = codec.decode("view", codec.encode("view", view))
    assert out["psi"] == psi.tolist() and out["target"] == psi[::-1].tolist()
    assert out["costs"] == costs and out["target_index"] == index and out["cost"] == cost


@pytest.mark.parametrize("topic, change, words", [
    ("scan", {"distance": np.ones(3)}, "distance"),
    ("scan", {"quality": np.full(360, 300)}, "quality"),
    ("view", {"target": np.ones(5)}, "target"),
    ("view", {"psi": np.ones(0), "target": np.ones(0)}, "bins"),
    ("state", {"t": float("nan")}, "Out of range float"),
    ("control", {"mode": object()}, "cannot encode"),
])
def test_messages_the_wire_cannot_carry_are_value_errors(topic, change, words):
    with pytest.raises(ValueError, match=words):
        codec.encode(topic, {**messages()[topic], **change})


def test_unknown_topic_is_refused():
    with pytest.raises(ValueError, match="unknown topic"):
        codec.encode("gossip", {})


@pytest.mark.parametrize("topic", codec.BINARY_TOPICS)
def test_truncated_or_foreign_binary_payloads_are_refused(topic):
    payload = codec.encode(topic, messages()[topic])
    for bad in (payload[:-1], payload + b"\0", payload[:3], payload[:10]):
        with pytest.raises(ValueError):
            codec.decode(topic, bad)
    other = "view" if topic == "scan" else "scan"
    with pytest.raises(ValueError, match="not a carbot message"):
        codec.decode(other, payload)
    newer = struct.pack("<2sBB", b"CB", payload[2], codec.VERSION + 1) + payload[4:]
    with pytest.raises(ValueError, match="version 2"):
        codec.decode(topic, newer)


def test_json_payload_of_another_version_is_refused():
    with pytest.raises(ValueError, match="version-1"):
        codec.decode("state", b'{"v": 2, "state": "moving"}')
    with pytest.raises(ValueError, match="not JSON"):
        codec.decode("health", b"\xff")
