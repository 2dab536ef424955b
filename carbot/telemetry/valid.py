"""A payload decoded and checked against its topic's JSON Schema: what the laptop side trusts (laptop only).

`valid(topic, payload) -> dict` raises ValueError for anything the display
or the recorder must not act on: an undecodable payload, or a JSON message
whose fields are not the schema's (the binary topics' decoders check their
own). Needs jsonschema (the monitor extra).
"""

from __future__ import annotations

from typing import Any

import jsonschema

from carbot.telemetry import codec
from carbot.telemetry.schemas import SCHEMAS

_VALIDATORS = {topic: jsonschema.Draft202012Validator(SCHEMAS[topic]) for topic in codec.JSON_TOPICS}


def valid(topic: str, payload: bytes) -> dict[str, Any]:
    message = codec.decode(topic, payload)
    if topic in _VALIDATORS:
        error = jsonschema.exceptions.best_match(_VALIDATORS[topic].iter_errors(message))
        if error is not None:
            raise ValueError(f"{topic}: {error.message}")
    return message
