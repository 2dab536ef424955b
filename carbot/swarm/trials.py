"""The swarm's Monte Carlo table: formation x ESC reverse mode x controller mode x furniture, random starts
(carbot.trials runs them)."""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path

import numpy as np

from carbot.sim.trials import text_table, whole
from carbot.swarm.config import check_cars, write_config
from carbot.swarm.run import STEP_BUDGET_S, run_swarm
from carbot.swarm.world import room_for, swarm_scene
from carbot.trials.job import Job, by_cell, grid
from carbot.trials.run import Runner

# The table's columns besides the formation, in the order they are listed (a job's options): a new
# column is a name here, its values in run_trials' grid, and its use in run_trial.
OPTIONS = ("reverse", "mode", "furniture")


def run_trial(job: Job, max_steps: int) -> dict:
    """One seeded swarm run of the job's formation with its options."""
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        config = Path(tmp) / "car.yaml"
        cars = check_cars(write_config(config, job.formation, job.option("reverse"), mode=job.option("mode")), None)
        scene = swarm_scene(room_for(job.formation), cars, job.seed, job.option("furniture"))
        result, _ = run_swarm(scene, config, max_steps, job.seed)
    return result.to_json()


def run_trials(trials: int, formations: list[str], options: Mapping[str, Sequence[str]], max_steps: int,
               runner: Runner | None = None) -> list[dict]:
    """`trials` seeds (0..trials-1) for every formation and every combination of the options' values
    (one list per name in OPTIONS, e.g. {"reverse": ["double_tap"], "mode": ["stepwise", "continuous"],
    "furniture": ["none", "random"]});
    a summary row per cell."""
    assert set(options) == set(OPTIONS), f"options {sorted(options)}, the table's columns are {OPTIONS}"
    with tempfile.TemporaryDirectory(prefix="carbot-swarm-") as tmp:
        for formation in formations:  # a bad formation fails here, not in a worker
            write_config(Path(tmp) / "check.yaml", formation)
    jobs = grid(formations, range(trials), {name: options[name] for name in OPTIONS})
    results = (runner or Runner()).run(partial(run_trial, max_steps=max_steps), jobs, "carbot swarm",
                                       {"max_steps": max_steps})
    return [_summarise(cell, cell_results) for cell, cell_results in by_cell(jobs, results)]


def _summarise(cell: dict, results: list[dict]) -> dict:
    formed = [r for r in results if r["converged"]]
    steps = np.array([r["steps"] for r in formed], dtype=float)
    times = np.array([r["time_to_form"] for r in formed], dtype=float)
    stepwise = cell["mode"] == "stepwise"  # a continuous car's "steps" are plans, not steps
    return {
        "formation": cell["formation"], "cars": results[0]["cars"], **{name: cell[name] for name in OPTIONS},
        "trials": len(results), "success_rate": len(formed) / len(results),
        "median_steps": float(np.median(steps)) if steps.size and stepwise else None,
        "p95_steps": float(np.percentile(steps, 95)) if steps.size and stepwise else None,
        "median_time_to_form": float(np.median(times)) if times.size else None,
        "p95_time_to_form": float(np.percentile(times, 95)) if times.size else None,
        "median_distance": float(np.median([r["distance"] for r in formed])) if formed else None,
        "trials_with_collision": sum(r["collisions"] > 0 for r in results),
        "trials_with_contact": sum(r["collisions"] + r["fixed_contacts"] + r["people_contacts"] > 0 for r in results),
        "worst_min_body_distance": min(r["min_body_distance"] for r in results),
        "median_sim_time": float(np.median([r["sim_time"] for r in results])),
        "ended": {why: sum(r["ended"] == why for r in results) for why in sorted({r["ended"] for r in results})},
    }


def format_table(rows: list[dict], max_steps: int) -> str:
    def seconds(value: float | None) -> str:
        return "-" if value is None else f"{value:.1f}"

    cells = [[r["formation"], str(r["cars"]), *(str(r[name]) for name in OPTIONS), str(r["trials"]),
              f"{100 * r['success_rate']:.1f}%", whole(r["median_steps"]), whole(r["p95_steps"]),
              seconds(r["median_time_to_form"]), seconds(r["p95_time_to_form"]), seconds(r["median_distance"]),
              str(r["trials_with_collision"]), str(r["trials_with_contact"]), f"{r['worst_min_body_distance']:.3f}"]
             for r in rows]
    return text_table(["formation", "cars", *OPTIONS, "trials", "success", "med st", "p95 st", "med s", "p95 s",
                       "med m", "collide", "contact", "min body"],
                      cells, f"(success: every controller in place at once and, on the true positions, Definition 2.3 "
                             f"within 2 delta and the shape within 0.10 m, within {max_steps} steps or "
                             f"{max_steps * STEP_BUDGET_S:.0f} s; med/p95 st: steps of the formed trials "
                             f"(stepwise); med/p95 s: simulated seconds to form; med m: the farthest a car drove, "
                             f"median of the formed trials; collide: trials with car bodies touching; contact: trials "
                             f"with a car touching anything (cars, walls, column, furniture, people); min body: "
                             f"least distance between two car bodies over all trials, m)")
