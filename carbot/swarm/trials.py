"""The swarm's Monte Carlo table: formation x ESC reverse mode x furniture, random starts, on all cores."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carbot.sim.trials import parallel_map, text_table, whole
from carbot.swarm.config import check_cars, write_config
from carbot.swarm.run import run_swarm
from carbot.swarm.world import room_for, swarm_scene


@dataclass(frozen=True)
class Trial:
    formation: str
    reverse: str
    seed: int
    max_steps: int
    furniture: str = "none"


def run_trial(trial: Trial) -> dict:
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        config = Path(tmp) / "car.yaml"
        cars = check_cars(write_config(config, trial.formation, trial.reverse), None)
        scene = swarm_scene(room_for(trial.formation), cars, trial.seed, trial.furniture)
        result, _ = run_swarm(scene, config, trial.max_steps, trial.seed)
    return {"formation": trial.formation, "reverse": trial.reverse, "furniture": trial.furniture,
            **result.to_json()}


def run_trials(trials: int, formations: list[str], reverses: list[str], max_steps: int, jobs: int | None = None,
               progress: bool = False, furniture: list[str] | None = None) -> list[dict]:
    """`trials` seeds (0..trials-1) for every formation, reverse mode and furniture; one summary row per cell."""
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        for formation in formations:  # a bad formation fails here, not in a worker
            write_config(Path(tmp) / "check.yaml", formation)
    cells = [(f, r, u) for f in formations for r in reverses for u in furniture or ["none"]]
    work = [Trial(f, r, seed, max_steps, u) for f, r, u in cells for seed in range(trials)]
    results = parallel_map(run_trial, work, jobs, progress, chunksize=1)
    return [_summarise(f, r, u, [x for x in results if (x["formation"], x["reverse"], x["furniture"]) == (f, r, u)])
            for f, r, u in cells]


def _summarise(formation: str, reverse: str, furniture: str, results: list[dict]) -> dict:
    steps = np.array([r["steps"] for r in results if r["converged"]], dtype=float)
    return {
        "formation": formation, "cars": results[0]["cars"], "reverse": reverse, "furniture": furniture,
        "trials": len(results),
        "success_rate": sum(r["converged"] for r in results) / len(results),
        "median_steps": float(np.median(steps)) if steps.size else None,
        "p95_steps": float(np.percentile(steps, 95)) if steps.size else None,
        "trials_with_collision": sum(r["collisions"] > 0 for r in results),
        "trials_with_contact": sum(r["collisions"] + r["fixed_contacts"] + r["people_contacts"] > 0 for r in results),
        "worst_min_body_distance": min(r["min_body_distance"] for r in results),
        "median_sim_time": float(np.median([r["sim_time"] for r in results])),
    }


def format_table(rows: list[dict], max_steps: int) -> str:
    cells = [[r["formation"], str(r["cars"]), r["reverse"], r["furniture"], str(r["trials"]),
              f"{100 * r['success_rate']:.1f}%", whole(r["median_steps"]), whole(r["p95_steps"]),
              str(r["trials_with_collision"]), str(r["trials_with_contact"]), f"{r['worst_min_body_distance']:.3f}"]
             for r in rows]
    return text_table(["formation", "cars", "reverse", "furniture", "trials", "success", "med st", "p95 st", "collide",
                       "contact", "min body"],
                      cells, f"(success: every controller in place at once and, on the true positions, Definition 2.3 "
                             f"within 2 delta and the shape within 0.10 m, within {max_steps} steps; collide: "
                             f"trials with car bodies touching; contact: trials with a car touching anything (cars, "
                             f"walls, column, furniture, people); min body: least distance between two car bodies "
                             f"over all trials, m)")
