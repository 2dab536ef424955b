"""The service around the control loop: start, READY, STATUS and WATCHDOG for systemd, signals, clean stop.

Whatever ends the run (SIGTERM, Ctrl-C, an exception, the dry run being
done), the throttle goes to neutral, the drive lets go of pigpiod, the lidar
stops, in that order.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Callable

from carbot.daemon.config import Loaded
from carbot.daemon.controller import Controller
from carbot.daemon.ports import DrivePort, ScanPort
from carbot.errors import UserError
from carbot.telemetry import TelemetrySink

log = logging.getLogger("carbot.daemon")


class Service:
    def __init__(self, loaded: Loaded, lidar: ScanPort, drive: DrivePort, telemetry: TelemetrySink, notifier,
                 seed: int | None = None):
        self.loaded = loaded
        self.lidar = lidar
        self.drive = drive
        self.telemetry = telemetry
        self.notifier = notifier
        self.controller = Controller(loaded, lidar, drive, telemetry, seed)
        self._loop: asyncio.AbstractEventLoop | None = None
        self.stopped_by: str | None = None  # "done" (the until condition), or the signal's name

    def on_command(self, command) -> None:
        """A validated telemetry command (carbot.telemetry.Command), from any thread."""
        loop = self._loop
        if loop is None:
            log.warning("command %s ignored: the service is not running", command.kind)
            return
        try:
            loop.call_soon_threadsafe(self._command, command)
        except RuntimeError:  # the loop has closed: the car is stopped anyway
            pass

    def _command(self, command) -> None:
        log.info("command: %s", command.kind)
        if command.kind == "stop":
            self.controller.estop()
        elif command.kind == "resume":
            self.controller.resume()
        else:
            try:
                self.controller.set_params(command.apply(self.controller.params))
            except UserError as exc:  # e.g. r_d above r_s, or places now closer than 2 r_s
                log.warning("parameters refused: %s", exc)

    async def run(self, until: Callable[[Controller], bool] | None = None, signals: bool = True) -> Controller:
        """Run until cancelled, a signal, or `until(controller)` holds after a state change."""
        loop = self._loop = asyncio.get_running_loop()
        control = asyncio.current_task()
        controller = self.controller
        stopped_by: list[str] = []

        def stop(why: str) -> None:
            if not stopped_by:
                stopped_by.append(why)
                self.stopped_by = why
                control.cancel()

        controller.listeners.append(lambda c: self.notifier.status(f"{c.state}: {c.reason}" if c.reason else c.state))
        if until is not None:
            controller.listeners.append(lambda c: until(c) and stop("done"))
        handled = [signal.SIGTERM, signal.SIGINT] if signals else []
        for sig in handled:
            loop.add_signal_handler(sig, stop, sig.name)
        helpers = [asyncio.create_task(self._announce_ready()), asyncio.create_task(self._feed_watchdog())]
        self.lidar.start()
        try:
            await controller.run()
        except asyncio.CancelledError:
            if not stopped_by:
                raise  # cancelled from outside: not ours to swallow
            control.uncancel()
            log.info("stopping (%s)", stopped_by[0])
        finally:
            for sig in handled:
                loop.remove_signal_handler(sig)
            for helper in helpers:
                helper.cancel()
            self.notifier.stopping()
            self._loop = None
            await asyncio.shield(self._shut_down())
        return controller

    async def _shut_down(self) -> None:
        try:
            await self.drive.close()
        finally:
            await self.lidar.close()
            self.telemetry.close()
            log.info("stopped")

    async def _announce_ready(self) -> None:
        await self.controller.ready.wait()
        self.notifier.ready()
        log.info("ready: the ESC is armed and the lidar scans")

    async def _feed_watchdog(self) -> None:
        """WATCHDOG=1 only while the control loop shows progress, so that a stuck loop gets restarted."""
        interval = self.notifier.watchdog_interval
        if interval is None:
            return
        safety, controller = self.loaded.config.safety, self.controller
        # The longest a healthy loop goes without a beat: one step, the settling after it, one wait.
        stalled_after = safety.max_step_s + self.loaded.config.controller.settle_s + 2 * safety.retry_s
        while True:
            if asyncio.get_running_loop().time() - controller.progress <= stalled_after:
                self.notifier.watchdog()
            else:
                log.error("the control loop shows no progress: not feeding the watchdog")
            await asyncio.sleep(interval)
