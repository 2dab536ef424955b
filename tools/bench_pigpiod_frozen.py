"""A frozen pigpiod while the car drives: the time until its pulses stop, carbot having it restarted.

    PYTHONPATH=.:tests .venv/bin/python tools/bench_pigpiod_frozen.py --runs 7

The fake pigpiod runs as its own process (`carbot fake-pigpiod`) and is frozen with SIGSTOP while a
PigpioDrive keeps it driving, as continuous mode's keepalive does. carbot's restart command here plays
systemd's stop of the unit (SIGTERM, then SIGCONT), on which the fake stops every pulse as pigpiod's
gpioTerminate does. Timed: from the SIGSTOP to the ESC's pulse change to 0 µs, read as it arrives.
Each run prints one line; the last line is the median and the maximum.
"""

from __future__ import annotations

import argparse
import signal
import statistics
import time

from pigpio_helpers import drive_config
from test_pigpiod_frozen import NEUTRAL, FakeProcess, keep_driving, systemd_stop

from carbot.drivers.servos import PigpioDrive
from carbot.fakes.pigpiod import wait_until


def one_run() -> float:
    fake = FakeProcess()
    try:
        with PigpioDrive(drive_config(fake.port, restart_frozen=systemd_stop(fake.proc.pid))) as drive:
            drive.set_speed(1.0)
            if not wait_until(lambda: fake.esc and fake.esc[-1][1] > NEUTRAL, 5.0):
                raise SystemExit("the car never drove")
            fake.proc.send_signal(signal.SIGSTOP)
            frozen = time.monotonic()
            keep_driving(drive, until=lambda: fake.proc.poll() is not None, timeout=5.0)
            fake.close()
        stopped, width = fake.esc[-1]
        if width != 0:
            raise SystemExit(f"the ESC was left at {width} µs")
        return stopped - frozen
    finally:
        fake.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    times = []
    for run in range(args.runs):
        times.append(one_run())
        print(f"run {run}: pulses off {times[-1]:.3f} s after the freeze", flush=True)
    print(f"freeze -> pulses off: median {statistics.median(times):.3f} s, max {max(times):.3f} s "
          f"over {len(times)} runs")


if __name__ == "__main__":
    main()
