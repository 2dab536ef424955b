"""The one place that runs a table's jobs: in this process, on local processes, or on a Dask cluster.

Whatever runs them, jobs finish in any order; each result is streamed to the results file as it
comes, and the results are handed back in the jobs' order, so a table is the same from one
process, a pool or a cluster (a trial is a pure function of its job: seeded, no shared state).
Dask (`distributed`) is imported only when a scheduler is given.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from carbot.errors import UserError
from carbot.trials.job import Job
from carbot.trials.progress import Progress
from carbot.trials.results import ResultsFile, plain

Trial = Callable[[Job], dict]  # a module-level function (or a functools.partial of one): workers import it


@dataclass(frozen=True)
class Runner:
    """Where and how a table runs: `workers` local processes (None: all cores; 1: this process), or the
    Dask scheduler at `scheduler`; results streamed to `json_out`, resumed from it with `resume`."""

    workers: int | None = None
    scheduler: str | None = None
    json_out: str | Path | None = None
    resume: bool = False
    progress: str = "off"

    def run(self, trial: Trial, jobs: Sequence[Job], table: str, settings: Mapping[str, Any]) -> list[dict]:
        """Every job's result, in the jobs' order. `table` and `settings` head the results file: a resumed
        file must have been written by the same table with the same settings."""
        out = ResultsFile(self.json_out, table, settings, self.resume) if self.json_out else None
        results = dict(out.done) if out else {}
        todo = [job for job in jobs if job not in results]
        finished = self._finished(trial, todo)  # connects to a cluster before the file is written
        progress = Progress(len(jobs), len(jobs) - len(todo), self.progress)
        try:
            if out:
                out.open()
            for job, result in finished:
                results[job] = plain(result)
                if out:
                    out.append(job, results[job])
                progress.advance()
        finally:
            finished.close()  # an interrupted table stops its pool or leaves the cluster at once
            progress.close()
            if out:
                out.close()
        return [results[job] for job in jobs]

    def _finished(self, trial: Trial, jobs: list[Job]) -> Generator[tuple[Job, dict], None, None]:
        if self.scheduler and jobs:
            return on_dask(trial, jobs, self.scheduler)
        workers = min(self.workers or os.cpu_count() or 1, len(jobs))
        if workers <= 1:
            return ((job, trial(job)) for job in jobs)
        return on_processes(trial, jobs, workers)


def on_processes(trial: Trial, jobs: list[Job], workers: int) -> Generator[tuple[Job, dict], None, None]:
    # multiprocessing's Pool, not concurrent.futures': an interrupted table terminates its workers
    # instead of waiting for their trials (minutes, in a large swarm). One job at a time per worker
    # (no chunks): a result streams out as soon as its trial ends.
    pool = multiprocessing.Pool(workers)
    try:
        yield from pool.imap_unordered(functools.partial(_keyed, trial), jobs, chunksize=1)
        pool.close()
    finally:
        pool.terminate()  # a no-op once every trial is done; else the rest need not run
        pool.join()


def _keyed(trial: Trial, job: Job) -> tuple[Job, dict]:
    return job, trial(job)


def on_dask(trial: Trial, jobs: list[Job], address: str) -> Generator[tuple[Job, dict], None, None]:
    """The jobs on the Dask cluster whose scheduler is at `address` (connected at once); its workers
    must have carbot installed at this version (they import the trial function by name)."""
    from distributed import Client

    try:
        client = Client(address, timeout=10)  # a refused connection is retried until then
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc})") from None
    return _on_client(client, trial, jobs)


def _on_client(client, trial: Trial, jobs: list[Job]) -> Generator[tuple[Job, dict], None, None]:
    from distributed import as_completed

    with client:  # closing the client releases (and so cancels) the trials not yet run
        futures = client.map(trial, jobs, pure=False)
        job_of = {future.key: job for future, job in zip(futures, jobs)}
        for future, result in as_completed(futures, with_results=True):
            yield job_of[future.key], result
