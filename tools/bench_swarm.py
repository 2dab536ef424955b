"""How a swarm step's cost grows with the number of cars: the wall time of one control cycle of every car.

    PYTHONPATH=. python tools/bench_swarm.py [--cars 4,7,15,30] [--steps 5]

Runs the in-process swarm (square4 in lab6x5, wedge7 in room10x8, and for 15
and 30 cars, which no formation file has, a grid of places 1.2 m apart in
room10x8) and times each car's planning (`Controller._plan`: perception,
assignment and the arc planner, i.e. one control cycle's computation) and
the world's lidar ray-casting; prints the medians per swarm step, i.e. summed
over all cars.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from carbot.daemon.controller import Controller
from carbot.swarm.config import write_config
from carbot.swarm.run import run_swarm
from carbot.swarm.world import swarm_scene
from carbot.world import A1M8

FORMATIONS = {4: "square4", 7: "wedge7"}
SPACING = 1.2  # m between neighbouring places of a generated grid formation


def grid_formation(cars: int, path: Path) -> str:
    """A near-square grid of `cars` places, written to `path` (no formation file has 15 or 30 places)."""
    side = int(np.ceil(np.sqrt(cars)))
    places = [[SPACING * (k % side), SPACING * (k // side)] for k in range(cars)]
    path.write_text(yaml.safe_dump({"name": f"grid{cars}", "positions": places}), encoding="utf-8")
    return str(path)


def timed(owner, name: str, into: list[float]) -> None:
    """Wrap owner.name so that each call's wall time lands in `into`."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            into.append(time.perf_counter() - start)

    setattr(owner, name, wrapper)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", default="4,7,15,30")
    parser.add_argument("--steps", type=int, default=5, help="swarm steps (max over cars) to run per size")
    args = parser.parse_args()
    plans: list[float] = []
    casts: list[float] = []
    timed(Controller, "_plan", plans)
    timed(A1M8, "revolution", casts)
    print(f"{'cars':>5} {'plan/step ms':>13} {'lidar/step ms':>14} {'total/step ms':>14}")
    for cars in [int(c) for c in args.cars.split(",")]:
        with tempfile.TemporaryDirectory() as tmp:
            formation = FORMATIONS.get(cars) or grid_formation(cars, Path(tmp) / "grid.yaml")
            config = Path(tmp) / "car.yaml"
            write_config(config, formation)
            plans.clear()
            casts.clear()
            scene = swarm_scene("lab6x5" if cars == 4 else "room10x8", cars, seed=0)
            run_swarm(scene, config, args.steps, seed=0)
            # A cycle per car per swarm step: the median cycle times the number of cars.
            plan, cast = statistics.median(plans) * cars * 1e3, statistics.median(casts) * cars * 1e3
            print(f"{cars:>5} {plan:13.1f} {cast:14.1f} {plan + cast:14.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
