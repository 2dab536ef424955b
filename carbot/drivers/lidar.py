"""The RPLiDAR A1M8: rplidar-roboticia behind deadlines, a reader thread and self-recovery.

    async with Lidar(LidarConfig(port="/dev/ttyUSB0")) as lidar:
        scan = await lidar.next_scan()          # the newest complete revolution
        lidar.state                             # "ok", "recovering" or "lost"

Sharp edges of rplidar-roboticia 0.9.5, each checked in its source, and what
this module does about them:

- `_read_response` polls `inWaiting()` in a loop with no deadline: a stalled
  or unplugged lidar hangs its caller forever. `_Device._read_response` reads
  with the serial timeout instead and raises on a short read.
- `get_info`/`get_health` return a message string instead of raising when
  bytes are pending; `start()` then dies unpacking it (ValueError). Ours raise.
- `get_health` reads the error code big-endian; the device sends it
  little-endian. Ours swaps it back, so logs and errors show the real code.
- `reset()` sleeps a fixed 2 s; ours waits `reset_wait_s`.
- Express-scan decoding is wrong (the dθ compensation is read as signed and
  the first sample of a capsule is placed one step late, Roboticia/RPLidar#4);
  we use the standard SCAN, which on an A1 gives the same 2000 samples/s.
- The device streams until told to stop, so after an unclean exit the next
  `start()` reads nodes where it expects a descriptor ("Incorrect descriptor
  starting bytes"). Every connect sends STOP and flushes before anything else.
- `iter_measures` raises on the first node whose flags are wrong ("Check
  bit not equal to 1", "New scan flags mismatch"), so one bad node, which
  real units send now and then, would cost the link. We read the bytes
  ourselves after the library's `start()` and decode them with
  `carbot.sensors.stream`, which drops such a node, resynchronises a
  slipped stream, and assembles revolutions as real units define them
  (start flag to start flag; see that module). It also checks the
  backlog between revolutions, where `iter_measures(max_buf_meas=N)`
  would stop and restart scanning mid-revolution.
- `iter_scans` hands out the first, partial revolution after a start. We
  drop everything before the first start flag.
- `start_motor`/`stop_motor` toggle DTR (the A1's motor line); on a pty that
  ioctl fails (ENOTTY). `_Serial` ignores that failure, logging it once.
"""

from __future__ import annotations

import asyncio
import atexit
import errno
import logging
import termios
import threading
import time
from collections import Counter, deque
from collections.abc import Callable

import rplidar
import serial

from carbot.sensors import LidarConfig, Scan, State, clean, to_scan
from carbot.sensors.stream import NODE_SIZE, RESYNC, Node, NodeDecoder

log = logging.getLogger(__name__)

REPORT_EVERY_S = 1.0  # what the reader drops goes to the log at most this often


class LidarFault(rplidar.RPLidarException):
    """The device or the link misbehaved; the reader resets the link."""


_dtr_logged = False


class _Serial(serial.Serial):
    """pyserial that tolerates a port without modem lines (a pty): setting DTR fails there."""

    def _update_dtr_state(self):
        global _dtr_logged
        try:
            super()._update_dtr_state()
        except OSError as exc:
            if exc.errno not in (errno.ENOTTY, errno.EINVAL):
                raise
            if not _dtr_logged:
                _dtr_logged = True
                log.warning("%s has no DTR line (a pty?): motor control by DTR ignored (%s)", self.port, exc)


class _Device(rplidar.RPLidar):
    """rplidar.RPLidar with the sharp edges listed in the module docstring filed off."""

    def __init__(self, config: LidarConfig, timeout: float):
        self._reset_wait_s = config.reset_wait_s
        super().__init__(config.port, config.baudrate, timeout, logger=log.getChild("rplidar"))

    def connect(self):
        # The library's connect, with our Serial class and a deadline on writes too.
        if self._serial is not None:
            self.disconnect()
        try:
            self._serial = _Serial(self.port, self.baudrate, parity=serial.PARITY_NONE,
                                   stopbits=serial.STOPBITS_ONE, timeout=self.timeout,
                                   write_timeout=self.timeout)
        except serial.SerialException as err:
            raise rplidar.RPLidarException(f"Failed to connect to the sensor due to: {err}") from None

    def set_timeout(self, seconds: float) -> None:
        if self._serial.timeout != seconds:
            self._serial.timeout = seconds

    def pending(self) -> int:
        return self._serial.in_waiting

    def read_bytes(self) -> bytes:
        """What has arrived, at least one node's worth, within the serial timeout."""
        data = self._serial.read(max(self._serial.in_waiting, NODE_SIZE))
        if not data:
            raise LidarFault(f"no data from the lidar for {self._serial.timeout:g} s")
        return data

    def cancel_read(self) -> None:
        self._serial.cancel_read()

    def _read_response(self, dsize):
        data = self._serial.read(dsize)  # returns within the serial timeout
        if len(data) != dsize:
            raise LidarFault(f"no data from the lidar for {self._serial.timeout:g} s")
        return data

    def get_info(self):
        return self._single_reply(super().get_info)

    def get_health(self):
        status, code = self._single_reply(super().get_health)
        return status, ((code & 0xFF) << 8) | (code >> 8)  # the library reads it big-endian

    @staticmethod
    def _single_reply(request):
        try:
            reply = request()
        except KeyError as exc:  # an unknown health status byte: a garbled reply
            raise LidarFault(f"garbled reply (status {exc})") from None
        if isinstance(reply, str):  # the library's "Data in buffer" message
            raise LidarFault(reply)
        return reply

    def reset(self):
        self.logger.info("Resetting the sensor")
        self._send_cmd(rplidar.RESET_BYTE)
        time.sleep(self._reset_wait_s)
        self.clean_input()


# What a misbehaving device or link can raise; anything else is a bug and ends the reader.
# termios.error: pyserial's flush on a port whose device has gone (EIO), not an OSError.
LINK_ERRORS = (rplidar.RPLidarException, serial.SerialException, OSError, termios.error)


def open_device(config: LidarConfig, timeout: float | None = None) -> _Device:
    """Open the port and bring the device to idle: STOP ends any stream a previous client left running."""
    device = _Device(config, config.read_timeout_s if timeout is None else timeout)
    try:
        device.stop()  # sends STOP, waits 0.1 s, flushes the input
    except LINK_ERRORS:
        close_device(device)
        raise
    return device


def close_device(device: _Device) -> None:
    """Stop scanning, stop the motor, close the port: each step tried even if the one before failed."""
    for step in (device.stop, device.stop_motor, device.disconnect):
        try:
            step()
        except LINK_ERRORS as exc:
            log.debug("while closing the lidar: %s", exc)


def read_info(config: LidarConfig) -> dict:
    """The device's info and health, for `carbot lidar info`."""
    device = open_device(config)
    try:
        info = device.get_info()
        status, code = device.get_health()
        return {**info, "health": status, "error_code": code}
    finally:
        close_device(device)


class Lidar:
    """The lidar as the asyncio service sees it: the newest scan and a state.

    A thread owns the device: it assembles revolutions, checks them and hands
    the newest to the event loop; older ones are dropped, so a slow consumer
    never works on stale data. Made for one consumer of `next_scan`.
    """

    def __init__(self, config: LidarConfig, *, clock: Callable[[], float] = time.monotonic):
        self.config = config
        self.clock = clock
        self.info: dict | None = None
        self.faults: deque[str] = deque(maxlen=100)  # why the link was reset, the latest last
        self.discarded: dict[str, int] = {}  # samples dropped and revolutions rejected, by why, so far
        self.problem = ""  # the latest reason a revolution was rejected or the link reset
        self._dropped: Counter[str] = Counter()  # the reader thread's own counts
        self._rejected: Counter[str] = Counter()
        self._reported: Counter[str] = Counter()
        self._reported_at = 0.0
        self._state: State = "recovering"
        self._latest: Scan | None = None
        self.listeners: list[Callable[[Scan], None]] = []  # every revolution, on the loop (ScanPort)
        self._taken = 0
        self._seq = 0  # the reader thread's count of revolutions handed out
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._device: _Device | None = None
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._changed: asyncio.Event | None = None
        self._lost_timer: asyncio.TimerHandle | None = None

    async def __aenter__(self) -> Lidar:
        self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._changed = asyncio.Event()
        self._arm_lost_timer()
        self._thread = threading.Thread(target=self._run, name="lidar-reader", daemon=True)
        self._thread.start()
        atexit.register(self._stop_thread)  # a forgotten close() still stops the device at exit

    async def close(self) -> None:
        atexit.unregister(self._stop_thread)
        await asyncio.to_thread(self._stop_thread)
        if self._lost_timer:
            self._lost_timer.cancel()

    @property
    def state(self) -> State:
        return self._state

    @property
    def latest(self) -> Scan | None:
        return self._latest

    async def next_scan(self, *, started_after: float | None = None) -> Scan:
        """The newest scan not handed out before (and, if given, started at or after `started_after`)."""
        while True:
            if self._error:
                raise self._error
            scan = self._latest
            if scan and scan.seq > self._taken and (started_after is None or scan.start >= started_after):
                self._taken = scan.seq
                return scan
            await self._changed.wait()

    async def wait_state(self, *states: State) -> State:
        """Wait until the state is one of `states`."""
        while self._state not in states:
            if self._error:
                raise self._error
            await self._changed.wait()
        return self._state

    # ---- the event loop side -----------------------------------------

    def _notify(self) -> None:
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    def _arm_lost_timer(self) -> None:
        if self._lost_timer:
            self._lost_timer.cancel()
        self._lost_timer = self._loop.call_later(self.config.lost_s, self._set_state, "lost")

    def _set_state(self, state: State) -> None:
        if state != self._state:
            if state == "lost" and self.problem:
                log.warning("lidar lost: %s", self.problem)
            else:
                log.info("lidar %s", state)
            self._state = state
            self._notify()

    def _deliver(self, scan: Scan) -> None:
        self._latest = scan
        self._arm_lost_timer()
        self._set_state("ok")
        self._notify()
        for listener in self.listeners:
            listener(scan)

    def _fault(self, reason: str) -> None:
        self.faults.append(reason)
        self.problem = reason
        if self._state == "ok":
            self._set_state("recovering")

    def _crashed(self, exc: BaseException) -> None:
        self._error = exc
        self._set_state("lost")
        self._notify()

    def _post(self, callback, *args) -> None:
        try:
            self._loop.call_soon_threadsafe(callback, *args)
        except RuntimeError:  # the loop is closed: nobody is listening any more
            self._stop.set()

    # ---- the reader thread -------------------------------------------

    def _stop_thread(self) -> None:
        self._stop.set()
        device = self._device
        if device is not None:
            try:
                device.cancel_read()
            except LINK_ERRORS:
                pass
        if self._thread and self._thread is not threading.current_thread():
            self._thread.join()

    def _run(self) -> None:
        backoff = 0.0
        while not self._stop.is_set():
            delivered = self._seq
            try:
                self._device = open_device(self.config, self.config.start_timeout_s)
                self._post(setattr, self, "info", self._device.get_info())
                self._read(self._device)
            except LINK_ERRORS as exc:
                if not self._stop.is_set():
                    log.warning("lidar: %s; resetting the link", exc)
                    self._post(self._fault, str(exc))
            except BaseException as exc:
                log.exception("lidar reader crashed")
                self._post(self._crashed, exc)
                raise
            finally:
                if self._device is not None:
                    close_device(self._device)
                    self._device = None
            if self._seq > delivered:
                backoff = 0.0  # it worked for a while: retry at once
            if self._stop.wait(backoff):
                break
            backoff = min(max(2 * backoff, self.config.backoff_min_s), self.config.backoff_max_s)

    def _read(self, device: _Device) -> None:
        """Hand out revolutions until asked to stop; raise on a fault of the link."""
        cfg = self.config
        device.start_motor()
        device.start("normal")  # the library's: health check, SCAN, its descriptor
        decoder = NodeDecoder(dropped=self._dropped)
        nodes: list[Node] | None = None  # None until a start flag: the first revolution is partial
        start = 0.0
        deadline = time.monotonic() + cfg.start_timeout_s
        first = True
        while not self._stop.is_set():
            data = device.read_bytes()
            now = time.monotonic()
            if first:
                device.set_timeout(cfg.read_timeout_s)  # data flows: from now on a gap is a stall
                first = False
            for node in decoder.feed(data):
                if node is RESYNC:
                    nodes = None  # nothing across a resync
                    continue
                new_scan, quality, angle, distance = node
                if new_scan:
                    stamp = self.clock()
                    if nodes is not None and self._hand_out(nodes, angle, start, stamp):
                        deadline = now + cfg.stall_s
                    nodes, start = [], stamp
                if nodes is not None:
                    nodes.append((quality, angle, distance))
            if now > deadline:
                raise LidarFault(f"no complete revolution for {cfg.stall_s:g} s")
            self._report(now)

    def _hand_out(self, nodes: list[Node], next_start: float, start: float, end: float) -> bool:
        """Deliver one revolution if it is clean (True), else count why not; raise if the reader fell behind."""
        revolution = clean(nodes, next_start, self.config)
        if isinstance(revolution, str):
            self._rejected[f"revolution rejected: {revolution}"] += 1
            self._post(setattr, self, "problem", revolution)
            return False
        self._dropped.update(revolution.dropped)
        self._seq += 1
        self._post(self._deliver, to_scan(self._seq, start, end, revolution, self.config))
        backlog = self._device.pending()
        if backlog > self.config.backlog_bytes:
            raise LidarFault(f"{backlog} bytes unread: the reader fell behind")
        return True

    def _report(self, now: float) -> None:
        """What was dropped or rejected since the last report, at most once a second."""
        if now - self._reported_at < REPORT_EVERY_S:
            return
        self._reported_at = now
        counts = self._dropped + self._rejected
        news = counts - self._reported
        if news:
            log.warning("lidar discarded %s", ", ".join(f"{n} ({why})" for why, n in sorted(news.items())))
            self._reported = counts
            self._post(setattr, self, "discarded", dict(counts))
