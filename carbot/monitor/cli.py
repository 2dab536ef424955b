"""`carbot monitor --text`: a table of the cars on the network, refreshed every second.

On a terminal the table redraws in place; piped or over a log, it is printed
whole each interval. The browser page of issue 7 is not built yet.
"""

from __future__ import annotations

import argparse
import sys
import time

from carbot.errors import UserError
from carbot.telemetry import laptop

CLEAR = "\x1b[H\x1b[2J"


def register(sub) -> None:
    p = sub.add_parser("monitor", help="watch every car's telemetry live (zenoh)",
                       description="Discover cars by their liveliness tokens and show their state, target, "
                                   "cost D, speed and health.")
    p.add_argument("--text", action="store_true", help="a text table in the terminal (the only view so far)")
    p.add_argument("--interval", type=float, default=1.0, metavar="S", help="seconds between refreshes (1)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds (default: until ^C)")
    laptop.add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.text:
        raise UserError("the browser monitor is not built yet: use carbot monitor --text")
    if args.interval <= 0:
        raise UserError("--interval must be above 0")
    from carbot.monitor.fleet import Fleet, table
    from carbot.telemetry.session import open_session

    config, source = laptop.config_from(args)
    fleet = Fleet()
    session = open_session(config, source)
    import zenoh  # present: open_session succeeded

    try:
        session.liveliness().declare_subscriber(
            "carbot/*", lambda s: fleet.liveliness(str(s.key_expr), s.kind == zenoh.SampleKind.PUT), history=True)
        session.declare_subscriber(
            "carbot/*/*", lambda s: fleet.sample(str(s.key_expr), s.payload.to_bytes(), time.monotonic()))
        redraw = sys.stdout.isatty()
        end = None if args.duration is None else time.monotonic() + args.duration
        while end is None or time.monotonic() < end:
            time.sleep(args.interval if end is None else max(0.0, min(args.interval, end - time.monotonic())))
            text = table(fleet.rows(time.monotonic()))
            print(CLEAR + text if redraw else text + "\n", flush=True)
    finally:
        session.close()
    return 0
