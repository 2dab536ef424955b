"""The control loop's and the safety limits' settings: the planner's, read by the daemon too."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from carbot.config import InvalidSetting, setting


@dataclass(frozen=True)
class ControllerConfig:
    mode: Literal["stepwise", "continuous"] = setting(
        "stepwise", doc="stepwise: scan at rest, plan, drive one step, stop (paper section 5); "
                        "continuous: plan on every scan while moving")
    settle_s: float = setting(0.3, minimum=0.0, maximum=5.0,
                              doc="after a step, wait this long for the car to come to rest before scanning")
    resume_factor: float = setting(2.0, minimum=1.0,
                                   doc="converged cars resume once their cost D exceeds resume_factor x delta")
    max_step: float = setting(0.5, above=0.0, maximum=2.0,
                              doc="longest step (m): the paper's cars moved in steps of a few decimetres")
    min_step: float = setting(0.02, minimum=0.0, doc="steps shorter than this (m) are not driven")
    give_way_after: tuple[int, int] = setting(
        (3, 15), doc="a car blocked for a random number of plans in this range (min, max) gives way: it "
                     "steps to where it leaves the nearest car most room")
    step_speed: float = setting(0.5, above=0.0, maximum=1.5,
                                doc="speed (m/s) a step is driven at; its length sets its time (at most 1.5, "
                                    "and at most what drive.throttle.speed_table reaches)")
    warm_goal: bool = setting(
        False, doc="start the search for the goal at the last plan's goal while the cars seen stand still among "
                  "themselves (a plan ~2x cheaper: docs/daemon.md)")

    def __post_init__(self) -> None:
        low, high = self.give_way_after
        if not 1 <= low <= high:
            raise ValueError(f"give_way_after must be [min, max] with 1 <= min <= max, not {list(self.give_way_after)}")
        if self.min_step >= self.max_step:
            raise InvalidSetting("min_step", f"{self.min_step} m is not below max_step ({self.max_step} m): "
                                             "no step would be driven")


@dataclass(frozen=True)
class SafetyConfig:
    body_gap: float = setting(0.25, above=0.0,
                              doc="closest this car's body may come to another car's (m, outline to outline, "
                                  "the outline perception fits); each stays on its side of the line "
                                  "halfway across the gap")
    wall_gap: float = setting(0.10, above=0.0, doc="closest the car's body may come to a wall (m)")
    point_gap: float = setting(0.10, above=0.0,
                               doc="closest the car's body may come to any lidar return (m): what perception "
                                   "took for no car (a missed car, a person, a box) is no less solid")
    column_clearance: float = setting(0.55, above=0.0,
                                      doc="closest the car's centre may come to the column's centre (m)")
    max_scan_age_s: float = setting(0.25, above=0.0, maximum=0.5,
                                    doc="while moving, no new scan for this long stops the car (lidar lost; at "
                                        "most 0.5: three scans of an A1 at 6.4 Hz)")
    max_step_s: float = setting(2.0, above=0.0, maximum=10.0, doc="longest a single step may last")
    retry_s: float = setting(0.5, above=0.0, maximum=2.0,
                             doc="while holding on a fault, how often to try again (also how long a step may "
                                 "overrun before the car is stopped)")
    column_hidden_s: float = setting(30.0, minimum=0.0, maximum=120.0,
                                     doc="with the column hidden (by another car, say), drive on the walls and "
                                         "the tracked heading for at most this long (s of driving: standing "
                                         "still, the heading cannot drift), then only by the corners seen "
                                         "empty, else hold")
