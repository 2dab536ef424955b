"""The wire encoding of every telemetry topic, version 1 (docs/telemetry.md).

`encode(topic, message) -> bytes` and `decode(topic, payload) -> dict`.
"scan" and "view" are binary: a 4-byte header (magic "CB", kind, version),
little-endian fields, then float32 (and uint8) arrays — a 400-return scan is
3.6 kB instead of ~15 kB of JSON. The others are JSON objects (UTF-8) with
`"v": 1` added. Decoded messages are plain JSON values (arrays as lists), the
shape the JSON Schemas in carbot/telemetry/schemas/ describe.

Encoding raises ValueError for a message it cannot represent; the sender
drops it and counts it. Decoding raises ValueError for a payload that is not
a version-1 message of its topic.

Every sample also carries, as its zenoh attachment, a sequence number per key
(u64, from 1, counting what the car handed to zenoh): a receiver sees from
its gaps what the network or zenoh's DROP lost (`sequence`, `counter`).
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

VERSION = 1
MAGIC = b"CB"
SCAN_KIND, VIEW_KIND = 1, 2
JSON_TOPICS = ("state", "perception", "pose", "control", "health")
BINARY_TOPICS = ("scan", "view")
TOPICS = BINARY_TOPICS + JSON_TOPICS

_HEAD = struct.Struct("<2sBB")
_SEQUENCE = struct.Struct("<Q")
_SCAN = struct.Struct("<QddI")     # seq, start, end (s, the car's clock), n
_VIEW = struct.Struct("<idII")     # target_index, cost, bins, targets
MAX_SAMPLES = 65536                # far above the A1M8's ~400 returns per revolution
MAX_BINS = 4096                    # Params.bins' own limit
MAX_TARGETS = 1024


def encoding(topic: str) -> str:
    """The zenoh encoding string published with each topic."""
    return "application/json" if topic in JSON_TOPICS else f"application/octet-stream;carbot.{topic}.v{VERSION}"


def encode(topic: str, message: dict) -> bytes:
    if topic == "scan":
        return _encode_scan(message)
    if topic == "view":
        return _encode_view(message)
    if topic in JSON_TOPICS:
        try:
            return json.dumps({"v": VERSION, **message}, default=_plain, allow_nan=False,
                              separators=(",", ":")).encode()
        except TypeError as exc:
            raise ValueError(f"{topic}: {exc}") from None
    raise ValueError(f"unknown topic {topic!r} (known: {', '.join(TOPICS)})")


def decode(topic: str, payload: bytes) -> dict[str, Any]:
    if topic in BINARY_TOPICS:
        kind = SCAN_KIND if topic == "scan" else VIEW_KIND
        body = _open(payload, kind)
        return _decode_scan(body) if topic == "scan" else _decode_view(body)
    if topic in JSON_TOPICS:
        try:
            message = json.loads(payload)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{topic}: not JSON ({exc})") from None
        if not isinstance(message, dict) or message.get("v") != VERSION:
            raise ValueError(f"{topic}: not a version-{VERSION} object")
        return message
    raise ValueError(f"unknown topic {topic!r}")


def _plain(value: Any) -> Any:
    """numpy values inside JSON messages (perception fields may be numpy floats)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot encode {type(value).__name__}")


def _f32(message: dict, name: str, n: int | None = None) -> np.ndarray:
    array = np.asarray(message[name], dtype="<f4")
    if array.ndim != 1 or (n is not None and array.size != n):
        raise ValueError(f"{name}: expected a flat array" + ("" if n is None else f" of {n} values"))
    return array


def _encode_scan(message: dict) -> bytes:
    angle = _f32(message, "angle")
    n = angle.size
    if n > MAX_SAMPLES:
        raise ValueError(f"scan: {n} samples, more than {MAX_SAMPLES}")
    distance = _f32(message, "distance", n)
    quality = np.asarray(message["quality"])
    if quality.shape != (n,) or (n and (quality.min() < 0 or quality.max() > 255)):
        raise ValueError(f"quality: expected {n} integers in 0..255")
    return b"".join((_HEAD.pack(MAGIC, SCAN_KIND, VERSION),
                     _SCAN.pack(int(message["seq"]), float(message["start"]), float(message["end"]), n),
                     angle.tobytes(), distance.tobytes(), quality.astype(np.uint8).tobytes()))


def _encode_view(message: dict) -> bytes:
    psi = _f32(message, "psi")
    bins = psi.size
    if not 0 < bins <= MAX_BINS:
        raise ValueError(f"view: {bins} bins, expected 1..{MAX_BINS}")
    target = _f32(message, "target", bins)
    costs = _f32(message, "costs")
    if costs.size > MAX_TARGETS:
        raise ValueError(f"view: {costs.size} costs, more than {MAX_TARGETS}")
    return b"".join((_HEAD.pack(MAGIC, VIEW_KIND, VERSION),
                     _VIEW.pack(int(message["target_index"]), float(message["cost"]), bins, costs.size),
                     psi.tobytes(), target.tobytes(), costs.tobytes()))


def _open(payload: bytes, kind: int) -> memoryview:
    body = memoryview(payload)
    if len(body) < _HEAD.size:
        raise ValueError("payload shorter than the header")
    magic, got_kind, version = _HEAD.unpack_from(body)
    if magic != MAGIC or got_kind != kind:
        raise ValueError("not a carbot message of this topic")
    if version != VERSION:
        raise ValueError(f"version {version}, this carbot reads version {VERSION}")
    return body[_HEAD.size:]


def _arrays(body: memoryview, offset: int, layout: list[tuple[str, str, int]]) -> dict[str, list]:
    need = offset + sum(np.dtype(dtype).itemsize * n for _, dtype, n in layout)
    if len(body) != need:
        raise ValueError(f"payload of {len(body)} bytes after the header, expected {need}")
    out = {}
    for name, dtype, n in layout:
        out[name] = np.frombuffer(body, dtype=dtype, count=n, offset=offset).tolist()
        offset += np.dtype(dtype).itemsize * n
    return out


def _decode_scan(body: memoryview) -> dict[str, Any]:
    if len(body) < _SCAN.size:
        raise ValueError("scan header truncated")
    seq, start, end, n = _SCAN.unpack_from(body)
    arrays = _arrays(body, _SCAN.size, [("angle", "<f4", n), ("distance", "<f4", n), ("quality", "u1", n)])
    return {"v": VERSION, "seq": seq, "start": start, "end": end, **arrays}


def _decode_view(body: memoryview) -> dict[str, Any]:
    if len(body) < _VIEW.size:
        raise ValueError("view header truncated")
    target_index, cost, bins, targets = _VIEW.unpack_from(body)
    arrays = _arrays(body, _VIEW.size, [("psi", "<f4", bins), ("target", "<f4", bins), ("costs", "<f4", targets)])
    return {"v": VERSION, "target_index": target_index, "cost": cost, **arrays}


def sequence(n: int) -> bytes:
    """The attachment of a key's n-th sample."""
    return _SEQUENCE.pack(n)


def counter(attachment: bytes | None) -> int | None:
    """The sequence number an attachment carries; None for none or a foreign one."""
    if attachment is None or len(attachment) != _SEQUENCE.size:
        return None
    return _SEQUENCE.unpack(attachment)[0]
