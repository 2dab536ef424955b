"""The daemon's own objects as telemetry messages, so that every publisher builds them alike.

    sink.publish("scan", scan_message(scan))            # carbot.drivers.lidar.Scan
    sink.publish("perception", perception_message(p))   # carbot.perception.Perception
    sink.publish("pose", pose_message(...))             # where the car and its swarm are, room frame

The other topics are the daemon's own values: docs/telemetry.md lists their fields.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from carbot.formation import placed
from carbot.perception.room import RoomPose, to_room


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


def pose_message(scan: int, pose: RoomPose | None, others: int, planned: np.ndarray | None, fresh: int,
                 remembered: int, target: int | None, places: np.ndarray | None) -> dict:
    """The car, its place and its neighbours in the room frame (carbot.perception.room), for one perception.

    `others`: how many other cars the formation has; `planned`: the neighbours
    planned with (M x 2, relative, global frame: Decision.relative), of which
    the first `fresh` are in this scan, the next `remembered` come from memory
    of earlier scans, and the rest are ghosts (cars the formation puts in a
    shadow, carbot.planner.hidden); `places`: Targets.places[target].
    """
    planned = np.empty((0, 2)) if planned is None else np.asarray(planned, dtype=float).reshape(-1, 2)
    message: dict[str, Any] = {"scan": scan, "known": pose is not None, "x": None, "y": None, "heading": None,
                               "source": "none", "target_index": -1, "place": None, "places": [],
                               "neighbours": [], "missing": others}
    if pose is None:
        return message
    at = to_room(pose, planned)
    kinds = ["seen"] * fresh + ["remembered"] * remembered
    kinds += ["ghost"] * (len(at) - len(kinds))
    message.update(x=pose.x, y=pose.y, heading=pose.heading, source=pose.source,
                   neighbours=[{"x": float(x), "y": float(y), "kind": kind} for (x, y), kind in zip(at, kinds)],
                   missing=max(0, others - len(at)))
    if target is not None and places is not None:
        formation = placed((pose.x, pose.y), at, places)
        message.update(target_index=target, place=formation[0].tolist(), places=formation.tolist())
    return message
