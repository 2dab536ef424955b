"""A recording read back with the plain `mcap` reader: JSON channels as dicts, Foxglove's protobuf ones as messages."""

from __future__ import annotations

import json

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def read(path) -> dict[str, tuple[str, list]]:
    """channel -> (schema name, messages in file order); each JSON channel's first message checked
    against the schema in the file (only the first: jsonschema takes milliseconds per scan)."""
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
            seen.setdefault(channel.topic, (schema.name, []))[1].append(data)
    return seen
