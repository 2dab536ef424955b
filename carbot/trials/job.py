"""One trial of a table: a formation, a seed and the options of its cell, and the grid of them all.

The options are the table's columns besides the formation (the sim's dynamics, assignment and
kernel; the swarm's reverse mode, and whatever else a table compares): a new column is one more
entry in the dict given to `grid`, and the job, its key in the results file and its cell follow.
Settings that are the same for every job of a table (the iterations, the step budget) are not
options: they go with the function that runs a job, and in the results file's header.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

Value = str | int | float | bool

# A record in the results file is the job's key and its result under "result": these names are taken.
RESERVED = ("formation", "seed", "result")


@dataclass(frozen=True)
class Job:
    formation: str
    seed: int
    options: tuple[tuple[str, Value], ...] = ()  # sorted by name: the same options make the same job

    @classmethod
    def make(cls, formation: str, seed: int, options: Mapping[str, Value] | None = None) -> Job:
        options = dict(options or {})
        taken = [name for name in options if name in RESERVED]
        if taken:
            raise ValueError(f"{', '.join(taken)}: not an option's name (a job's key has them already)")
        return cls(formation, int(seed), tuple(sorted(options.items())))

    def option(self, name: str) -> Value:
        return dict(self.options)[name]

    @property
    def cell(self) -> dict[str, Value]:
        """The table's row this job counts in: the key without the seed."""
        return {"formation": self.formation, **dict(self.options)}

    def key(self) -> dict[str, Value]:
        """What identifies the job in a results file: formation, seed, options, each a field."""
        return {"formation": self.formation, "seed": self.seed, **dict(self.options)}

    @classmethod
    def from_key(cls, key: Mapping[str, Value]) -> Job:
        options = {name: value for name, value in key.items() if name not in RESERVED}
        return cls.make(str(key["formation"]), int(key["seed"]), options)


def grid(formations: Sequence[str], seeds: Iterable[int], options: Mapping[str, Sequence[Value]]) -> list[Job]:
    """Every formation x every combination of the options' values x every seed, in that order (a table's
    rows in the order its options were listed, the seeds innermost)."""
    names = list(options)
    seeds = list(seeds)
    return [Job.make(formation, seed, dict(zip(names, values)))
            for formation in formations
            for values in itertools.product(*(options[name] for name in names))
            for seed in seeds]


def by_cell(jobs: Sequence[Job], results: Sequence[dict]) -> list[tuple[dict[str, Value], list[dict]]]:
    """The results grouped into the table's rows: (cell, its results), cells in the jobs' order."""
    rows: dict[tuple, tuple[dict[str, Value], list[dict]]] = {}
    for job, result in zip(jobs, results):
        cell = job.cell
        rows.setdefault(tuple(cell.items()), (cell, []))[1].append(result)
    return list(rows.values())
