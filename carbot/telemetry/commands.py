"""Commands to a car over zenoh: validation of what arrives on `carbot/<car>/cmd/<kind>`.

    carbot/<car>/cmd/stop      e-stop this car          body: empty or {}
    carbot/*/cmd/stop          e-stop every car         body: empty or {}
    carbot/<car>/cmd/resume    resume after a stop      body: empty or {}
    carbot/<car>/cmd/params    change parameters        body: JSON object of Params fields

`receive()` turns a key and payload into a `Command`, or logs why not and
returns None; it never raises. Parameters are validated with carbot.config
exactly like the `params:` of a config file: unknown keys, wrong types and
out-of-range values are refused with the ConfigError's message. Fields not in
the body keep their defaults for the cross-field checks (r_d < r_s), so send
r_d and r_s together when both move; `Command.apply` checks the change again
against the car's actual parameters.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Sized
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from carbot.config import ConfigError, load
from carbot.formation.params import Params

log = logging.getLogger(__name__)

KINDS = ("stop", "resume", "params")
ALL_CARS = "*"


class Payload(Sized, Protocol):
    """bytes, or zenoh's ZBytes: its length is known before it is copied (bytes(payload))."""

    def __bytes__(self) -> bytes: ...


class CommandRefused(ValueError):
    """A command that must not be acted on; the message says why."""


@dataclass(frozen=True)
class Command:
    kind: Literal["stop", "resume", "params"]
    params: tuple[tuple[str, Any], ...] = ()  # ("alpha", 2.5), ...: the validated changes, for kind "params"

    def apply(self, current: Params) -> Params:
        """`current` with the changes; ConfigError if together they break a cross-field rule."""
        return load(Params, {**dataclasses.asdict(current), **dict(self.params)}, source="params command")


def parse(key: str, payload: Payload, car: str, max_bytes: int) -> Command:
    """The command for this key and payload; CommandRefused otherwise."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != "carbot" or parts[2] != "cmd":
        raise CommandRefused("key is not carbot/<car>/cmd/<kind>")
    if parts[1] not in (car, ALL_CARS):
        raise CommandRefused(f"addressed to {parts[1]!r}, this car is {car!r}")
    kind = parts[3]
    if kind not in KINDS:
        raise CommandRefused(f"unknown command {kind!r} (known: {', '.join(KINDS)})")
    if len(payload) > max_bytes:
        raise CommandRefused(f"payload of {len(payload)} bytes, more than {max_bytes}")
    body = _json(bytes(payload))
    if kind != "params":
        if body not in (None, {}):
            raise CommandRefused(f"{kind} takes no body")
        return Command(kind)
    if not isinstance(body, dict) or not body:
        raise CommandRefused("params needs a JSON object of parameter names and values")
    try:
        params = load(Params, body, source="params command")
    except ConfigError as exc:
        raise CommandRefused(str(exc)) from None
    return Command("params", tuple((name, getattr(params, name)) for name in body))


def receive(key: str, payload: Payload, car: str, max_bytes: int) -> Command | None:
    """`parse`, with a refusal logged instead of raised."""
    try:
        return parse(key, payload, car, max_bytes)
    except CommandRefused as exc:
        log.warning("command on %s refused: %s", key, exc)
        return None


def _json(payload: bytes) -> Any:
    if not payload.strip():
        return None
    try:
        return json.loads(payload.decode("utf-8"))  # NaN/Infinity load as floats; load() refuses them
    except (ValueError, RecursionError) as exc:  # bad UTF-8, bad JSON, an integer too long to convert
        raise CommandRefused(f"body is not JSON ({type(exc).__name__})") from None

