"""Have an unresponsive pigpiod restarted, because only its exit stops the pulses it leaves on.

A frozen or wedged pigpiod keeps the last servo pulses going: the Pi's DMA engine makes them, and
carbot's motion script, which would go neutral by itself, runs inside the frozen daemon. What still
stops them is pigpiod's own SIGTERM handler (gpioTerminate resets the DMA channels) or a new pigpiod
starting (gpioInitialise resets them too); `systemctl restart pigpiod` gives both, in that order:
SIGTERM (and SIGCONT, for a stopped one), SIGKILL after the unit's TimeoutStopSec, then a fresh
start. carbot may run that one command through the polkit rule in systemd/ (docs/drive.md).

The command runs in a thread of its own, so the control loop never waits for it, and at most once
every RESTART_INTERVAL_S: a restart takes about a second, and a second one would kill the new
pigpiod while it starts.
"""

from __future__ import annotations

import logging
import shlex
import subprocess
import threading
import time

log = logging.getLogger(__name__)

RESTART_INTERVAL_S = 10.0
COMMAND_TIMEOUT_S = 10.0  # a systemctl that hangs (D-Bus gone) is given up, not waited for


class PigpiodRestarter:
    def __init__(self, command: tuple[str, ...], clock=time.monotonic):
        self.command = command
        self._clock = clock
        self._last: float | None = None
        self.requests = 0  # commands started, for the tests and the health message

    def request(self, reason: str) -> None:
        """Run the restart command, unless there is none or one ran less than RESTART_INTERVAL_S ago."""
        now = self._clock()
        if not self.command or (self._last is not None and now - self._last < RESTART_INTERVAL_S):
            return
        self._last = now
        self.requests += 1
        log.warning("pigpiod does not answer (%s): running `%s` so that its exit stops the pulses",
                    reason, shlex.join(self.command))
        threading.Thread(target=self._run, daemon=True, name="pigpiod-restart").start()

    def _run(self) -> None:
        try:
            done = subprocess.run(self.command, capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                                  stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as exc:
            log.error("cannot restart pigpiod: `%s`: %s", shlex.join(self.command), exc)
            return
        if done.returncode != 0:
            said = (done.stderr or done.stdout).strip().splitlines()
            log.error("cannot restart pigpiod: `%s` exited %d%s", shlex.join(self.command), done.returncode,
                      f": {said[-1]}" if said else "")
