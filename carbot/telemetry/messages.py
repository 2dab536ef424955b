"""The daemon's own objects as telemetry messages, so that every publisher builds them alike.

    sink.publish("scan", scan_message(scan))            # carbot.drivers.lidar.Scan
    sink.publish("perception", perception_message(p))   # carbot.perception.Perception

The other topics are the daemon's own values: docs/telemetry.md lists their fields.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def scan_message(scan: Any) -> dict:
    """A Scan (seq, start, end, angle, distance, quality) as the "scan" message; the arrays are not copied."""
    return {"seq": scan.seq, "start": scan.start, "end": scan.end,
            "angle": scan.angle, "distance": scan.distance, "quality": scan.quality}


def _fields(record: Any) -> dict:
    """A flat dataclass (numbers and strings) as a dict: `dataclasses.asdict` without its deep copy,
    which cost more than the rest of the message, every scan."""
    return {field.name: getattr(record, field.name) for field in dataclasses.fields(record)}


def perception_message(perception: Any) -> dict:
    """A Perception as the "perception" message (global frame, relative to the lidar, m and rad)."""
    return {
        "status": perception.status,
        "reason": perception.reason,
        "heading": perception.heading,
        "column": None if perception.column is None else list(perception.column),
        "neighbours": [_fields(n) for n in perception.neighbours],
        "walls": [_fields(w) for w in perception.walls],
        "points": perception.points,
    }
