"""Monte Carlo over random starts: how often, how fast and how safely the algorithm converges."""

from __future__ import annotations

from dataclasses import asdict, replace
from functools import partial

import numpy as np

from carbot.formation import Params
from carbot.shipped import names
from carbot.sim.points import simulate
from carbot.sim.scenario import Scenario, build
from carbot.trials.job import Job, by_cell, grid
from carbot.trials.run import Runner

# The table's columns besides the formation, in the order they are listed (a job's options).
OPTIONS = ("dynamics", "assignment", "kernel")


def run_trial(job: Job, scenario: Scenario) -> dict:
    """One random start (the job's seed) of the job's formation, dynamics, assignment and kernel."""
    scenario = replace(scenario, formation=job.formation, dynamics=job.option("dynamics"),
                       params=replace(scenario.params, assignment=job.option("assignment"),
                                      kernel=job.option("kernel")))
    formation, start, sensing = build(scenario, trial=job.seed)
    result = simulate(formation, scenario.params, start, scenario.dynamics, scenario.iterations, sensing)
    return {"converged": result.converged, "iterations": result.success_iteration,
            "min_distance": result.min_distance, "collisions": result.collisions,
            "shape_error": result.shape_error, "definition_iteration": result.definition_iteration,
            "shape_error_at_definition": result.shape_error_at_definition}


def run_trials(scenario: Scenario, trials: int, formations: list[str], dynamics: list[str],
               assignments: list[str], kernels: list[str], runner: Runner | None = None) -> list[dict]:
    """Every cell of formation x dynamics x assignment x kernel, `trials` random starts each (seeds
    0..trials-1 drawn from the scenario's start seed)."""
    jobs = grid(formations, range(trials), dict(zip(OPTIONS, (dynamics, assignments, kernels))))
    settings = asdict(scenario)  # what every job shares; its formation, dynamics, assignment and kernel
    del settings["formation"], settings["dynamics"], settings["params"]["assignment"], settings["params"]["kernel"]
    results = (runner or Runner()).run(partial(run_trial, scenario=scenario), jobs, "carbot sim", settings)
    return [_summarise(cell, cell_results, scenario) for cell, cell_results in by_cell(jobs, results)]


def _summarise(cell: dict, results: list[dict], scenario: Scenario) -> dict:
    its = np.array([r["iterations"] for r in results if r["converged"]], dtype=float)
    at_def = [r["shape_error_at_definition"] for r in results if r["shape_error_at_definition"] is not None]
    return {
        "formation": cell["formation"], **{name: cell[name] for name in OPTIONS}, "trials": len(results),
        "success_rate": sum(r["converged"] for r in results) / len(results),
        "median_iterations": float(np.median(its)) if its.size else None,
        "p95_iterations": float(np.percentile(its, 95)) if its.size else None,
        "worst_min_distance": min(r["min_distance"] for r in results),
        "trials_with_collision": sum(r["collisions"] > 0 for r in results),
        # How much Definition 2.3 (D < delta) says on its own: the shape error when it first held.
        "definition_2_3_rate": sum(r["definition_iteration"] is not None for r in results) / len(results),
        "median_shape_error_at_definition_2_3": (float(np.median(at_def)) if at_def else None),
        "max_iterations": scenario.iterations,
    }


def text_table(headings: list[str], rows: list[list[str]], note: str) -> str:
    """A plain-text table: the first `text` columns left-aligned, numbers right-aligned, a rule under the
    headings, the note last. Cells come formatted; a column is as wide as its widest."""
    widths = [max([len(h)] + [len(row[i]) for row in rows]) for i, h in enumerate(headings)]
    numeric = [all(row[i][:1].isdigit() or row[i][:1] in "-." for row in rows) for i in range(len(headings))]

    def line(cells: list[str]) -> str:
        return " ".join(c.rjust(w) if num else c.ljust(w) for c, w, num in zip(cells, widths, numeric))

    head = line(headings)
    return "\n".join([head, "-" * len(head), *(line(row) for row in rows), note])


def whole(value: float | None) -> str:
    """A table cell for a count that may be missing."""
    return "-" if value is None else f"{value:.0f}"


def format_table(rows: list[dict], params: Params) -> str:
    cells = [[r["formation"], r["dynamics"], r["assignment"], r["kernel"], f"{100 * r['success_rate']:.1f}%",
              whole(r["median_iterations"]), whole(r["p95_iterations"]), f"{r['worst_min_distance']:.3f}",
              str(r["trials_with_collision"])] for r in rows]
    return text_table(["formation", "dynamics", "assign", "kernel", "success", "med it", "p95 it", "min dist",
                       "collide"], cells,
                      f"(r_d = {params.r_d} m: a collision is a pair closer than r_d; "
                      f"success = D < delta for all under one permutation and shape error <= 0.10 m)")


def known_formations() -> list[str]:
    return names("formations")
