"""What the monitor knows about each car: the latest message of every topic, and when it came.

Fed from zenoh's threads (`sample`, `liveliness`), read by the display
(`rows`, `snapshot`); a lock keeps the two apart. No zenoh here: keys and
bytes in. JSON messages are checked against their schema before the display
trusts their fields (binary ones are checked by their decoder); a message
that fails either is counted against its car, not shown.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import dataclass, field

from carbot.telemetry import codec
from carbot.telemetry.valid import valid

log = logging.getLogger(__name__)

COLUMNS = ("car", "link", "state", "reason", "target", "D", "speed", "lidar", "drive", "lost", "age")
HISTORY = 600  # (time, value) pairs of D and of speed kept per car for the page's plots: 10 min at 1 Hz steps
TRAIL = 300    # room-frame positions kept per car for the map's trail: minutes of steps


@dataclass
class Car:
    alive: bool = False
    latest: dict[str, dict] = field(default_factory=dict)  # topic -> decoded message
    last_seen: float | None = None                         # monotonic time of its last message
    bad: int = 0                                           # payloads that did not decode
    lost: int = 0                                          # samples missing from the keys' sequence numbers
    sequence: dict[str, int] = field(default_factory=dict) # topic -> last sequence number seen
    cost: deque = field(default_factory=lambda: deque(maxlen=HISTORY))   # (t, D) from views
    speed: deque = field(default_factory=lambda: deque(maxlen=HISTORY))  # (t, speed) from controls
    trail: deque = field(default_factory=lambda: deque(maxlen=TRAIL))    # (x, y) in the room, from poses


class Fleet:
    def __init__(self):
        self._cars: dict[str, Car] = {}
        self._lock = threading.Lock()

    def liveliness(self, key: str, alive: bool) -> None:
        parts = key.split("/")
        if len(parts) == 2 and parts[0] == "carbot":
            with self._lock:
                self._cars.setdefault(parts[1], Car()).alive = alive

    def sample(self, key: str, payload: bytes, now: float, sequence: int | None = None) -> None:
        """One sample; `sequence` is its attachment's number (codec.counter), None when it has none."""
        parts = key.split("/")
        if len(parts) != 3 or parts[0] != "carbot" or parts[2] not in codec.TOPICS:
            return  # commands and anything else under carbot/** are not telemetry
        car, topic = parts[1], parts[2]
        if sequence is not None:
            with self._lock:
                _count_gap(self._cars.setdefault(car, Car()), topic, sequence)
        try:
            message = valid(topic, payload)
        except ValueError as exc:
            with self._lock:
                entry = self._cars.setdefault(car, Car())
                entry.bad += 1
            if entry.bad == 1:
                log.warning("%s: bad %s message (%s); further ones are counted", car, topic, exc)
            return
        with self._lock:
            entry = self._cars.setdefault(car, Car())
            entry.latest[topic] = message
            entry.last_seen = now
            if topic == "view":
                entry.cost.append((now, message["cost"]))
            elif topic == "control":
                entry.speed.append((now, message["speed"]))
            elif topic == "pose" and message["known"]:
                point = (message["x"], message["y"])
                if not entry.trail or entry.trail[-1] != point:
                    entry.trail.append(point)

    def rows(self, now: float) -> list[dict[str, str]]:
        with self._lock:
            return [_row(name, car, now) for name, car in sorted(self._cars.items())]


    def snapshot(self, now: float) -> dict:
        """Everything the browser page draws, as JSON values: times are seconds before `now`."""
        with self._lock:
            return {"cars": {
                name: {"row": _row(name, car, now), "latest": dict(car.latest),
                       "cost": [(round(t - now, 3), d) for t, d in car.cost],
                       "speed": [(round(t - now, 3), v) for t, v in car.speed],
                       "trail": [(round(x, 3), round(y, 3)) for x, y in car.trail]}
                for name, car in sorted(self._cars.items())}}


def _count_gap(car: Car, topic: str, sequence: int) -> None:
    last = car.sequence.get(topic)
    if last is not None and sequence > last:
        car.lost += sequence - last - 1
    car.sequence[topic] = sequence  # a smaller number: the car restarted, count from here


def _row(name: str, car: Car, now: float) -> dict[str, str]:
    state, view = car.latest.get("state", {}), car.latest.get("view", {})
    control, health = car.latest.get("control", {}), car.latest.get("health", {})
    return {
        "car": name,
        "link": ("alive" if car.alive else "gone") + (f" ({car.bad} bad)" if car.bad else ""),
        "state": state.get("state", "-"),
        "reason": state.get("reason", "") or "-",
        "target": str(view["target_index"]) if view else "-",
        "D": f"{view['cost']:.4g}" if view else "-",
        "speed": f"{control['speed']:.2f}" if control else "-",
        "lidar": health.get("lidar", "-"),
        "drive": health.get("drive", "-"),
        "lost": str(car.lost),
        "age": "-" if car.last_seen is None else f"{now - car.last_seen:.1f}s",
    }


def table(rows: list[dict[str, str]], reason_width: int = 32) -> str:
    """A plain-text table, one line per car."""
    if not rows:
        return "no cars yet (waiting for liveliness tokens under carbot/*)"
    cells = [{c: r[c] if c != "reason" else _clip(r[c], reason_width) for c in COLUMNS} for r in rows]
    widths = {c: max(len(c), *(len(r[c]) for r in cells)) for c in COLUMNS}
    lines = ["  ".join(c.ljust(widths[c]) for c in COLUMNS)]
    lines += ["  ".join(r[c].ljust(widths[c]) for c in COLUMNS) for r in cells]
    return "\n".join(line.rstrip() for line in lines)


def _clip(text: str, width: int) -> str:
    return text if len(text) <= width else text[:width - 1] + "…"
