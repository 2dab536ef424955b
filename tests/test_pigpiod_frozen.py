"""A frozen pigpiod: carbot has it restarted, and its exit stops the pulses it was left emitting.

The fake pigpiod runs as its own process (`carbot fake-pigpiod`), frozen for real with SIGSTOP: on a
Pi the DMA engine would go on with the last pulses, and carbot's motion script, inside the frozen
daemon, cannot go neutral. The restart command given to carbot here is what `systemctl restart`
does first to a unit's process (SIGTERM, then SIGCONT); the fake ends on it as pigpiod's handler
does (gpioTerminate resets the DMA: every pulse stops).
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pigpio_helpers import ESC_GPIO, NEUTRAL, drive_config

from carbot.drivers.drive import DriveState, DriveUnavailable
from carbot.drivers.pigpiod_restart import PigpiodRestarter
from carbot.drivers.servos import PigpioDrive
from carbot.fakes.pigpiod import FakePigpiod, wait_until

pytestmark = pytest.mark.slow  # processes and real time

ROOT = Path(__file__).resolve().parents[1]


class FakeProcess:
    """`carbot fake-pigpiod` as a process, its pulse lines read as they arrive."""

    def __init__(self, port: int = 0):
        self.proc = subprocess.Popen([sys.executable, "-m", "carbot.cli", "fake-pigpiod", "--port", str(port)],
                                     env={**os.environ, "PYTHONPATH": str(ROOT)}, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.port = int(self.proc.stdout.readline().rsplit(":", 1)[1])
        self.esc: list[tuple[float, int]] = []  # (arrival, width) of each ESC pulse change
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            _, _, _, gpio, width, _ = line.split()  # "  1.234 s  GPIO 18  1500 µs"
            if int(gpio) == ESC_GPIO:
                self.esc.append((time.monotonic(), int(width)))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
            self.proc.kill()
        self.proc.wait()
        self._reader.join(5)


def systemd_stop(pid: int) -> list[str]:
    """The command carbot is given to restart pigpiod, as what `systemctl restart` does first: SIGTERM, SIGCONT."""
    return [sys.executable, "-c", f"import os, signal; os.kill({pid}, signal.SIGTERM); os.kill({pid}, signal.SIGCONT)"]


def keep_driving(drive: PigpioDrive, until, timeout: float) -> None:
    """What continuous mode's keepalive does: set the speed every refresh_s, whatever it raises."""
    deadline = time.monotonic() + timeout
    while not until() and time.monotonic() < deadline:
        try:
            drive.set_speed(1.0)
        except DriveUnavailable:
            pass
        time.sleep(drive.config.refresh_s)


def test_a_frozen_pigpiod_is_restarted_and_its_exit_stops_the_pulses():
    fake = FakeProcess()
    try:
        with PigpioDrive(drive_config(fake.port, restart_frozen=systemd_stop(fake.proc.pid))) as drive:
            drive.set_speed(1.0)
            assert wait_until(lambda: fake.esc and fake.esc[-1][1] > NEUTRAL, 5.0), "the car never drove"
            fake.proc.send_signal(signal.SIGSTOP)
            frozen = time.monotonic()
            keep_driving(drive, until=lambda: fake.proc.poll() is not None, timeout=5.0)
            assert fake.proc.poll() is not None, "the frozen pigpiod was never ended"
            assert drive.state == DriveState.PIGPIO_LOST
            assert drive.restarter.requests == 1
            fake._reader.join(5)
            stopped_at, width = fake.esc[-1]
            assert width == 0, f"the ESC was left at {width} µs: {fake.esc} rc {fake.proc.returncode}"
            # carbot's call times out (call_timeout_s), then the command and the signal: well under a second.
            assert stopped_at - frozen <= 1.0

            # systemd starts a new pigpiod on the same port: carbot reconnects, re-arms at neutral, drives.
            fake = FakeProcess(fake.port)
            keep_driving(drive, until=lambda: drive.state == DriveState.MOVING, timeout=10.0)
            assert drive.state == DriveState.MOVING
            assert fake.esc[0][1] == NEUTRAL
            assert drive.restarter.requests == 1  # a refused connection meanwhile is no freeze
    finally:
        fake.close()


@pytest.fixture
def marker(tmp_path):
    """A restart command that only appends a line to a file: how often, and whether, it ran."""
    path = tmp_path / "restarts"
    return path, (sys.executable, "-c", f"open({str(path)!r}, 'a').write('restart\\n')")


def restarts(path: Path) -> int:
    return path.read_text().count("restart") if path.exists() else 0


def test_a_hung_pigpiod_is_restarted_once_a_gone_one_never(marker):
    path, command = marker
    with FakePigpiod() as fake:
        with PigpioDrive(drive_config(fake.port, restart_frozen=command, reconnect_max_s=0.2)) as drive:
            drive.set_speed(1.0)
            fake.hang()
            keep_driving(drive, until=lambda: restarts(path) > 0, timeout=3.0)
            assert restarts(path) == 1
            keep_driving(drive, until=lambda: False, timeout=1.5)  # still hung: more timeouts, no new restart
            assert restarts(path) == 1 and drive.restarter.requests == 1
    with FakePigpiod() as fake:
        with PigpioDrive(drive_config(fake.port, restart_frozen=command)) as drive:
            drive.set_speed(1.0)
            fake.crash()  # pigpiod exited: its pulses stopped with it, and systemd restarts it
            keep_driving(drive, until=lambda: False, timeout=1.0)
            assert drive.state == DriveState.PIGPIO_LOST
            assert restarts(path) == 1


def test_a_failing_restart_is_one_line_and_never_an_exception(caplog):
    restarter = PigpiodRestarter((sys.executable, "-c", "import sys; print('Access denied', file=sys.stderr); "
                                                        "sys.exit(1)"))
    with caplog.at_level(logging.WARNING, logger="carbot.drivers.pigpiod_restart"):
        restarter.request("TimeoutError: timed out")
        deadline = time.monotonic() + 10
        while not any(r.levelno == logging.ERROR for r in caplog.records) and time.monotonic() < deadline:
            time.sleep(0.01)
        restarter.request("TimeoutError: timed out")  # within the interval: not run again
    errors = [r.getMessage() for r in caplog.records if r.levelno == logging.ERROR]
    assert len(errors) == 1 and errors[0].endswith("exited 1: Access denied")
    assert restarter.requests == 1


def test_a_missing_command_is_one_line(caplog):
    restarter = PigpiodRestarter(("/nonexistent/systemctl", "restart", "pigpiod.service"))
    with caplog.at_level(logging.ERROR, logger="carbot.drivers.pigpiod_restart"):
        restarter.request("timed out")
        deadline = time.monotonic() + 10
        while not caplog.records and time.monotonic() < deadline:
            time.sleep(0.01)
    assert [r.getMessage().startswith("cannot restart pigpiod: `/nonexistent/systemctl restart")
            for r in caplog.records] == [True]
