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


def perception_message(perception: Any) -> dict:
    """A Perception as the "perception" message (global frame, relative to the lidar, m and rad)."""
    return {
        "status": perception.status,
        "reason": perception.reason,
        "heading": perception.heading,
        "column": None if perception.column is None else list(perception.column),
        "neighbours": [dataclasses.asdict(n) for n in perception.neighbours],
        "walls": [dataclasses.asdict(w) for w in perception.walls],
        "points": perception.points,
    }
