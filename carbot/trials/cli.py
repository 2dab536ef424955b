"""The options every `--trials` table takes, and the Runner they describe, checked before anything runs."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from carbot import extras
from carbot.errors import UserError
from carbot.trials.progress import MODES

if TYPE_CHECKING:
    from carbot.trials.run import Runner


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=None, help="trials: local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="trials: run them on the Dask cluster whose scheduler is at ADDRESS (e.g. "
                        "tcp://10.0.0.5:8786) instead of local processes; needs carbot[cluster]")
    p.add_argument("--json-out", metavar="FILE",
                   help="trials: write each trial's result to FILE as it finishes (JSON Lines)")
    p.add_argument("--resume", action="store_true",
                   help="trials: keep the results already in --json-out FILE and run only the others")
    p.add_argument("--progress", choices=MODES, default="auto",
                   help="trials: progress on stderr: a bar (tqdm), plain lines, or none (default auto: "
                        "the bar on a terminal, lines elsewhere)")


def runner(args: argparse.Namespace) -> Runner:
    """The Runner the options ask for; a missing package or a contradiction is a UserError now, not
    minutes into the table."""
    if args.jobs is not None and args.jobs < 1:
        raise UserError(f"--jobs: expected a positive number, got {args.jobs}")
    if args.scheduler is not None:
        if args.jobs is not None:
            raise UserError("--jobs and --scheduler: one or the other (the cluster has its own workers)")
        extras.require("distributed", "--scheduler")
    if args.resume and not args.json_out:
        raise UserError("--resume needs --json-out FILE: the file it resumes from")
    if args.progress == "bar":
        extras.require("tqdm", "--progress bar")
    from carbot.trials.run import Runner  # the pool's imports: for a table only

    return Runner(workers=args.jobs, scheduler=args.scheduler, json_out=args.json_out, resume=args.resume,
                  progress=args.progress)
