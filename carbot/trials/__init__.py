"""Monte Carlo tables: trials as jobs, run on local processes or a Dask cluster, streamed to a file.

A trial is a Job (formation, seed and a dict of options); `carbot sim` and `carbot swarm` each make
a grid of jobs and give them, with the function that runs one, to a Runner. The pieces:

- carbot.trials.job: the Job, its key (what identifies it in a results file) and the grid of jobs;
- carbot.trials.results: the JSON Lines file of results, read back to resume;
- carbot.trials.run: the one place that runs a list of jobs (in-process, a process pool or Dask);
- carbot.trials.progress: the progress bar (tqdm) or plain lines;
- carbot.trials.cli: the options both commands share (--jobs, --scheduler, --json-out, --resume, --progress).

Nothing is imported here: every `carbot` command builds its parser with carbot.trials.cli, and the
daemon's start must not pay for the pool's imports.
"""

