"""A recording read back with the plain `mcap` reader: JSON channels as dicts, Foxglove's protobuf ones as messages."""

from __future__ import annotations

import json

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def read(path) -> dict[str, tuple[str, list]]:
    """channel -> (schema name, messages in log time order); each JSON channel's first message checked
    against the schema in the file (only the first: jsonschema takes milliseconds per scan)."""
    return {topic: (schema, [data for _, data in timed]) for topic, (schema, timed) in read_timed(path).items()}


def read_timed(path) -> dict[str, tuple[str, list[tuple[int, object]]]]:
    """`read`, each message with its log time (unix ns)."""
    seen: dict[str, tuple[str, list]] = {}
    decode = DecoderFactory()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "json":
                assert schema.encoding == "jsonschema"
                data = json.loads(message.data)
                if channel.topic not in seen:
                    jsonschema.validate(data, json.loads(schema.data))
            else:
                assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
                data = decode.decoder_for(channel.message_encoding, schema)(message.data)
            seen.setdefault(channel.topic, (schema.name, []))[1].append((message.log_time, data))
    return seen
