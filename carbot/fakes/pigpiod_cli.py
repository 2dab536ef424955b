"""`carbot fake-pigpiod`: the fake pigpiod as a process, for dry runs on a laptop."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time


def register(sub) -> None:
    p = sub.add_parser("fake-pigpiod", help="serve pigpio's socket protocol without a Pi (dry runs, tests)",
                       description="Serve pigpio's socket protocol on a TCP port, with stored scripts, and print "
                                   "every servo pulse change. Point carbot at it with PIGPIO_PORT or the config.")
    p.add_argument("--port", type=int, default=8888, help="TCP port (default 8888, pigpiod's; 0 picks a free one)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--quiet", action="store_true", help="do not print pulse changes")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from carbot.errors import UserError
    from carbot.fakes.pigpiod import FakePigpiod

    started = time.monotonic()

    def show(change) -> None:
        print(f"{change.t - started:10.3f} s  GPIO {change.gpio:2d}  {change.width:4d} µs", flush=True)

    fake = FakePigpiod(args.host, args.port, on_change=None if args.quiet else show)
    try:
        fake.start()
    except OSError as exc:
        raise UserError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
    print(f"fake pigpiod listening on {args.host}:{fake.port}", flush=True)
    # As pigpiod's own handler: SIGTERM and SIGHUP (and ^C) run gpioTerminate, which resets the DMA
    # channels, so every pulse stops (printed as 0 µs) before the process ends.
    done = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(signum, lambda *_: done.set())
    try:
        # Timed: Python runs a handler in the main thread only between bytecodes, and an untimed
        # wait is not woken when the kernel hands the signal to another thread (numpy's, the fake's).
        while not done.wait(0.05):
            pass
    finally:
        fake.crash()
        fake.close()
    print("fake pigpiod stopped", file=sys.stderr)
    return 0
