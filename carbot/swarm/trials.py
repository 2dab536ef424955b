"""The swarm's Monte Carlo table: formation x ESC reverse mode x controller mode, random starts, on all cores."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carbot.sim.trials import parallel_map, text_table, whole
from carbot.swarm.config import check_cars, write_config
from carbot.swarm.run import STEP_BUDGET_S, run_swarm
from carbot.swarm.world import room_for, swarm_scene


@dataclass(frozen=True)
class Trial:
    formation: str
    reverse: str
    seed: int
    max_steps: int
    mode: str = "stepwise"  # controller.mode of every car


def run_trial(trial: Trial) -> dict:
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        config = Path(tmp) / "car.yaml"
        cars = check_cars(write_config(config, trial.formation, trial.reverse, mode=trial.mode), None)
        result, _ = run_swarm(swarm_scene(room_for(trial.formation), cars, trial.seed), config, trial.max_steps,
                              trial.seed)
    return {"formation": trial.formation, "reverse": trial.reverse, **result.to_json()}


Cell = tuple[str, str, str]  # formation, reverse mode, controller mode


def run_trials(trials: int, formations: list[str], reverses: list[str], max_steps: int, jobs: int | None = None,
               progress: bool = False, modes: tuple[str, ...] = ("stepwise",)) -> list[dict]:
    """`trials` seeds (0..trials-1) for every formation, reverse mode and controller mode; one summary
    row per cell."""
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        for formation in formations:  # a bad formation fails here, not in a worker
            write_config(Path(tmp) / "check.yaml", formation)
    cells: list[Cell] = [(f, r, m) for f in formations for m in modes for r in reverses]
    work = [Trial(f, r, seed, max_steps, m) for f, r, m in cells for seed in range(trials)]
    results = parallel_map(run_trial, work, jobs, progress, chunksize=1)
    return [_summarise(cell, [x for x in results if (x["formation"], x["reverse"], x["mode"]) == cell])
            for cell in cells]


def _summarise(cell: Cell, results: list[dict]) -> dict:
    formation, reverse, mode = cell
    formed = [r for r in results if r["converged"]]
    steps = np.array([r["steps"] for r in formed], dtype=float)
    times = np.array([r["time_to_form"] for r in formed], dtype=float)
    return {
        "formation": formation, "cars": results[0]["cars"], "reverse": reverse, "mode": mode,
        "trials": len(results), "success_rate": len(formed) / len(results),
        "median_steps": float(np.median(steps)) if steps.size and mode == "stepwise" else None,
        "p95_steps": float(np.percentile(steps, 95)) if steps.size and mode == "stepwise" else None,
        "median_time_to_form": float(np.median(times)) if times.size else None,
        "p95_time_to_form": float(np.percentile(times, 95)) if times.size else None,
        "median_distance": float(np.median([r["distance"] for r in formed])) if formed else None,
        "trials_with_collision": sum(r["collisions"] > 0 for r in results),
        "worst_min_body_distance": min(r["min_body_distance"] for r in results),
        "median_sim_time": float(np.median([r["sim_time"] for r in results])),
        "ended": {why: sum(r["ended"] == why for r in results) for why in sorted({r["ended"] for r in results})},
    }


def format_table(rows: list[dict], max_steps: int) -> str:
    def seconds(value: float | None) -> str:
        return "-" if value is None else f"{value:.1f}"

    cells = [[r["formation"], str(r["cars"]), r["reverse"], r["mode"], str(r["trials"]),
              f"{100 * r['success_rate']:.1f}%", whole(r["median_steps"]), whole(r["p95_steps"]),
              seconds(r["median_time_to_form"]), seconds(r["p95_time_to_form"]), seconds(r["median_distance"]),
              str(r["trials_with_collision"]), f"{r['worst_min_body_distance']:.3f}"] for r in rows]
    return text_table(["formation", "cars", "reverse", "mode", "trials", "success", "med st", "p95 st", "med s",
                       "p95 s", "med m", "collide", "min body"],
                      cells, f"(success: every controller in place at once and, on the true positions, Definition 2.3 "
                             f"within 2 delta and the shape within 0.10 m, within {max_steps} steps or "
                             f"{max_steps * STEP_BUDGET_S:.0f} s; med/p95 st: steps of the formed trials "
                             f"(stepwise); med/p95 s: simulated seconds to form; med m: the farthest a car drove, "
                             f"median of the formed trials; collide: trials with car bodies touching; min body: "
                             f"least distance between two car bodies over all trials, m)")
