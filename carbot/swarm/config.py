"""The config file every car of a swarm loads for itself: the defaults, the formation, a few settings."""

from __future__ import annotations

from pathlib import Path

import yaml

from carbot.daemon.config import Loaded, load_config
from carbot.errors import UserError


def write_config(path: Path, formation: str, reverse: str = "double_tap", arm_s: float | None = None,
                 mode: str = "stepwise") -> Loaded:
    """Write a daemon config to `path` for this formation, ESC reverse mode and controller mode (arm_s:
    the ESC's arming wait, shortened for real-time runs); load it, so that a bad formation fails here."""
    throttle: dict = {"reverse": reverse}
    if arm_s is not None:
        throttle["arm_s"] = arm_s
    settings = {"car": "swarm", "formation": {"file": formation}, "drive": {"throttle": throttle},
                "controller": {"mode": mode}}
    path.write_text(yaml.safe_dump(settings), encoding="utf-8")
    return load_config(path)


def check_cars(loaded: Loaded, cars: int | None) -> int:
    """The number of cars (None: one per place). Any other number than the places is a UserError: a
    car's view matches a place's only when every place is taken."""
    places = len(loaded.formation)
    if cars is not None and cars != places:
        raise UserError(f"--cars {cars}: formation {loaded.formation.name!r} has {places} places; the swarm "
                        f"needs one car per place")
    return places
