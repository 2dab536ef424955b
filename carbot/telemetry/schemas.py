"""JSON Schemas (draft 2020-12) of every telemetry topic, version 1, as decoded by carbot.telemetry.codec.

Kept as Python so they ship inside the package with no data files; `carbot
record` writes them into MCAP files, the tests validate messages against them.
Objects are closed (additionalProperties false): a new field is a new version.
"""

from __future__ import annotations

from typing import Any

from carbot.telemetry.codec import VERSION

DRAFT = "https://json-schema.org/draft/2020-12/schema"
STATES = ["starting", "arming", "scanning", "planning", "moving", "settling", "converged", "holding", "stopping"]

_NUMBER = {"type": "number"}
_NUMBERS = {"type": "array", "items": _NUMBER}
_OPTIONAL_NUMBER = {"type": ["number", "null"]}
_COUNT = {"type": "integer", "minimum": 0}
_POINT = {**_NUMBERS, "minItems": 2, "maxItems": 2}


def _object(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    properties = {"v": {"const": VERSION, "description": "schema version"}, **properties}
    return {"$schema": DRAFT, "title": f"carbot.{title}", "description": description, "type": "object",
            "properties": properties, "required": list(properties), "additionalProperties": False}


def _record(properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "object", "properties": properties, "required": list(properties), "additionalProperties": False}


SCHEMAS: dict[str, dict[str, Any]] = {
    "state": _object("state", "the daemon's state machine, on every change", {
        "state": {"enum": STATES},
        "reason": {"type": "string", "description": "why it is in this state, for people"},
        "step": _COUNT,
        "t": {"type": "number", "description": "s, the daemon's clock"},
    }),
    "scan": _object("scan", "one lidar revolution (binary on the wire, float32 arrays)", {
        "seq": _COUNT,
        "start": {"type": "number", "description": "its first sample, s, the lidar driver's clock (monotonic)"},
        "end": {"type": "number", "description": "its last sample, same clock"},
        "angle": {**_NUMBERS, "description": "rad, body frame, counter-clockwise"},
        "distance": {**_NUMBERS, "description": "m"},
        "quality": {"type": "array", "items": {"type": "integer", "minimum": 0, "maximum": 255}},
    }),
    "perception": _object("perception", "what perception made of the scan (positions global frame, m)", {
        "status": {"type": "string"},
        "reason": {"type": "string"},
        "heading": {**_OPTIONAL_NUMBER, "description": "rad, CCW from east"},
        "column": {"oneOf": [{"type": "null"}, {**_NUMBERS, "minItems": 2, "maxItems": 2}]},
        "neighbours": {"type": "array", "items": _record({
            "x": _NUMBER, "y": _NUMBER, "range": _NUMBER, "bearing": _NUMBER, "yaw": _NUMBER, "points": _COUNT})},
        "walls": {"type": "array", "items": _record({
            "side": {"enum": ["north", "east", "south", "west"]}, "distance": _NUMBER, "points": _COUNT})},
        "points": _COUNT,
    }),
    "pose": _object("pose", "the car, its place and its neighbours in the room frame, with every perception "
                            "(origin the column's centre, x east, y north, m; docs/telemetry.md)", {
        "scan": {**_COUNT, "description": "seq of the scan perceived"},
        "known": {"type": "boolean", "description": "false: this perception cannot place the car (x, y null)"},
        "x": _OPTIONAL_NUMBER,
        "y": _OPTIONAL_NUMBER,
        "heading": {**_OPTIONAL_NUMBER, "description": "rad, CCW from east"},
        "source": {"enum": ["column", "walls", "none"], "description": "what gave the position"},
        "target_index": {"type": "integer", "minimum": -1, "description": "the chosen place, -1 for none"},
        "place": {"oneOf": [{"type": "null"}, _POINT], "description": "the chosen place"},
        "places": {"type": "array", "items": _POINT,
                   "description": "the formation where this car sees it, its own place first"},
        "neighbours": {"type": "array", "items": _record({
            "x": _NUMBER, "y": _NUMBER,
            "kind": {"enum": ["seen", "remembered", "ghost"],
                     "description": "in this scan, kept from earlier ones, or put in a shadow by the formation"}}),
            "description": "the cars it plans with"},
        "missing": {**_COUNT, "description": "other cars of the formation it plans without (lost)"},
    }) | {"if": {"properties": {"known": {"const": True}}},  # known: a position and a heading to draw
          "then": {"properties": {"x": _NUMBER, "y": _NUMBER, "heading": _NUMBER}}},
    "view": _object("view", "the view psi and the chosen target psi_obj (binary on the wire)", {
        "psi": _NUMBERS,
        "target": {**_NUMBERS, "description": "psi_obj, as many bins as psi"},
        "target_index": {"type": "integer", "description": "the chosen formation position, -1 for none"},
        "cost": {"type": "number", "description": "D(psi, psi_obj)"},
        "costs": {**_NUMBERS, "description": "D against every target"},
    }),
    "control": _object("control", "the step the controller chose", {
        "steering": {**_NUMBER, "description": "rad"},
        "speed": {**_NUMBER, "description": "m/s"},
        "duration": {**_NUMBER, "minimum": 0, "description": "s"},
        "direction": {**_NUMBER, "description": "rad, global frame"},
        "distance": {**_NUMBER, "description": "m"},
        "mode": {"type": "string"},
    }),
    "health": _object("health", "the car's health, about once a second", {
        "lidar": {"type": "string"},
        "drive": {"type": "string"},
        "cycle_ms": _NUMBER,
        "latency_ms": _NUMBER,
        "cpu_temp_c": _OPTIONAL_NUMBER,
        "telemetry_dropped": {**_COUNT, "description": "messages this car's telemetry dropped so far"},
        "lidar_discarded": {"type": "object", "additionalProperties": _COUNT,
                            "description": "lidar samples dropped and revolutions rejected so far, by why"},
        "belief": {"oneOf": [{"type": "null"}, _record({"cars": _COUNT, "unconfirmed": _COUNT, "static": _COUNT,
                                                        "see_through": _COUNT})],
                   "description": "the last plan's things fitted as cars, sorted out over scans "
                                  "(carbot/planner/roommap.py): cars (moved in where the room was seen "
                                  "empty), unconfirmed (kept), static (furniture, left out), see_through "
                                  "(a ray through the centre: no car)"},
    }),
}

# Added after version 1 was fixed: optional, so that every earlier health message stays valid.
SCHEMAS["health"]["required"].remove("belief")
