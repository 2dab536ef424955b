"""The car's step planner: one perception in, the step this car drives out (the paper's planner on a car).

    from carbot.planner import CarModel, PlanState, StepPlanner

    planner = StepPlanner(CarModel(targets, params, controller, safety, footprint, bicycle,
                                   reverse=True, column_size=0.30))
    decision = planner.plan(seen, returns, PlanState(speed=0.4, converged=False))

Anything with `plan(seen, returns, state) -> Decision` is a `Planner` the
daemon can drive. numpy and scipy only; no I/O, no clock.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from carbot.perception import Perception
from carbot.planner.decide import CarModel, Decision, PlanState, decide, look_closer, own_view
from carbot.planner.motion import CarStep, Footprint
from carbot.planner.neighbours import NeighbourMemory

__all__ = ["CarModel", "CarStep", "Decision", "Footprint", "NeighbourMemory", "PlanState", "Planner", "StepPlanner",
           "look_closer", "own_view"]


class Planner(Protocol):
    def plan(self, seen: Perception, returns: np.ndarray, state: PlanState) -> Decision:
        """The step for an ok perception; `returns`: the scan's points (relative, global frame, m)."""
        ...


class StepPlanner:
    """The planner of `carbot.planner.decide`: the paper's agent finds the goal, the car drives there as a car can."""

    def __init__(self, car: CarModel):
        self.car = car
        self.last: Decision | None = None  # the last plan's: with controller.warm_goal, where the next search starts

    def plan(self, seen: Perception, returns: np.ndarray, state: PlanState) -> Decision:
        self.last = decide(seen, returns, self.car, state, self.last if self.car.controller.warm_goal else None)
        return self.last
