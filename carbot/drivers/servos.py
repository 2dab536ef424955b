"""Steering servo and ESC through pigpiod, bounded so that a dead carbot stops the car.

Every movement runs inside pigpiod as the stored script MOTION_SCRIPT, which
puts the throttle back to neutral by itself when the step's time is up or
when carbot has not refreshed it for `deadman_s`, whichever comes first. A
crash, `kill -9`, a hung Python or a frozen userspace therefore stops the car
within `deadman_s`. A frozen pigpiod cannot do that: the Pi's DMA engine keeps
the last pulses going without it. When pigpiod stops answering, carbot has it
restarted (`restart_frozen`, carbot.drivers.pigpiod_restart): its exit stops
the pulses, and the ESC's signal-loss cut-off stops the motor.

Every call to pigpiod is bounded in time. pigpio's client has no timeouts:
its sockets block forever, so a hung pigpiod hangs the caller. The command
socket gets a timeout (`call_timeout_s`); a timeout leaves the request/reply
stream out of step, so the client is thrown away and the drive is
`pigpio_lost`. Connecting (`pigpio.pi()`, which blocks on both its sockets)
runs in a worker thread with a deadline instead, since the client creates its
sockets inside the constructor. The notification socket is left blocking: it
is idle by design, and a timeout there would kill the client's thread. Both
rely on the client's attributes `sl.s` and `_notify` (pigpio 1.78, pinned in
pyproject); tests run the real client so a change there shows.

When pigpiod is lost nothing moves; the next call after the backoff
reconnects, stores the script again and re-arms the ESC before any motion.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from dataclasses import dataclass

import pigpio

from carbot.drive_config import DriveConfig
from carbot.drivers.calibration import (
    MAX_PULSE_US,
    MIN_PULSE_US,
    clamp_pulse,
    slew,
    steering_pulse,
    throttle_pulse,
)
from carbot.drivers.drive import Drive, DriveError, DriveState, DriveUnavailable
from carbot.drivers.pigpiod_restart import PigpiodRestarter

# Parameters of MOTION_SCRIPT. PROCU overwrites p0..pN-1, so the ones carbot
# changes while a script runs come first: [steer] steers, [steer, throttle,
# refresh] feeds the deadman, [steer, neutral, refresh, 0] stops.
(P_STEER, P_THROTTLE, P_REFRESH, P_STEP_US, P_ESC_GPIO, P_STEER_GPIO, P_NEUTRAL, P_TICK_MS,
 P_DEADMAN_US, P_MARK) = range(10)
# p9 marks a script as carbot's, so that a carbot that starts after a crash
# can find the scripts its predecessors left in pigpiod (which has 32 slots).
CARBOT_MARK = 0x0CA4B07
MAX_SCRIPTS = 32

# Times are measured on pigpiod's own microsecond clock (TICK), not by
# counting ticks, so a slow or loaded loop cannot stretch them. carbot feeds
# the deadman by changing the refresh number p2; the script notes the time of
# each new number, and goes neutral as soon as the last one is deadman_us old
# or the step has lasted step_us (differences of TICK wrap like pigpiod's int
# arithmetic, so a step may last up to 35 minutes). Otherwise it re-sends
# both pulses, so updated parameters take effect, and waits a tick. A stop
# request only takes effect between instructions, and the script's last act
# is the neutral pulse, so it never leaves the throttle open.
MOTION_SCRIPT = (
    "tick sta v0 sta v1 "          # v0: when the step began; v1: when the last refresh came
    "lda p2 sta v2 "               # v2: the refresh number last seen
    "tag 0 "
    "tick sta v3 "                 # v3: now
    "lda p2 cmp v2 jz 2 "          # a new refresh number?
    "sta v2 lda v3 sta v1 "        #   note it, and when
    "tag 2 "
    "lda v3 sub v1 cmp p8 jp 1 "   # deadman: silent for deadman_us
    "lda v3 sub v0 cmp p3 jp 1 "   # the step's time is up
    "s p5 p0 "                     # steering
    "s p4 p1 "                     # throttle
    "mils p7 "
    "jmp 0 "
    "tag 1 "
    "s p4 p6"                      # throttle neutral; the script ends here
)

ENDLESS_US = 2**31 - 1  # a continuous motion: only the deadman ends it


class _Lost(Exception):
    """pigpiod did not answer in time (frozen), or the connection broke."""

    def __init__(self, reason: str, frozen: bool = False):
        super().__init__(reason)
        self.frozen = frozen


@dataclass
class _Backoff:
    first: float
    longest: float
    wait: float = 0.0
    next_try: float = 0.0

    def failed(self, now: float) -> None:
        self.wait = min(self.longest, self.wait * 2 if self.wait else self.first)
        self.next_try = now + self.wait

    def reset(self) -> None:
        self.wait = 0.0
        self.next_try = 0.0


class PigpioDrive(Drive):
    def __init__(self, config: DriveConfig | None = None, clock=time.monotonic):
        self.config = config or DriveConfig()
        self._clock = clock
        self._lock = threading.RLock()  # one pigpio conversation at a time
        self._interrupt = threading.Event()  # stop() cuts a running step short
        self._pi = None
        self._script_id: int | None = None
        self._state = DriveState.DISCONNECTED
        self._reason = ""
        self._backoff = _Backoff(self.config.reconnect_min_s, self.config.reconnect_max_s)
        self.restarter = PigpiodRestarter(self.config.restart_frozen, clock)
        self._desynced = False
        self._steer_us = self.config.steering.centre_us
        self._throttle_us = self.config.throttle.neutral_us
        self._last_speed_update = 0.0
        self._last_steer_update = 0.0
        self._reverse_armed = False  # double tap done, and no forward pulse since
        self._motion_ends = 0.0  # when the running script goes neutral at the latest
        self._refresh_number = 0

    # -- state -----------------------------------------------------------------------

    @property
    def state(self) -> DriveState:
        # pigpiod ends a motion by itself; say so once it must have, without asking it.
        if self._state == DriveState.MOVING and self._clock() > self._motion_ends:
            return DriveState.READY
        return self._state

    @property
    def reason(self) -> str:
        """Why the drive is pigpio_lost, in words."""
        return self._reason

    # -- the Drive port --------------------------------------------------------------

    def start(self) -> None:
        with self._lock:
            if self._state == DriveState.CLOSED:
                raise DriveUnavailable("the drive is closed")
            self._connect(arm=True)

    def steer(self, angle: float) -> None:
        with self._lock:
            self._ensure_ready()
            self._slew_steering(steering_pulse(self.config.steering, angle))
            if self._state == DriveState.MOVING:
                self._call(self._pi.update_script, self._script_id, [self._steer_us])
            else:
                self._call(self._pi.set_servo_pulsewidth, self.config.steering.gpio, self._steer_us)

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self._ensure_ready()
            target = self._throttle_target(speed)
            if self._needs_double_tap(target):
                self._double_tap()
            now = self._clock()
            if self._state == DriveState.MOVING and self._script_running():
                self._slew_throttle(target, now - self._last_speed_update)
                self._refresh()
            else:
                self._settle()
                self._slew_throttle(target, self.config.refresh_s)
                self._run(ENDLESS_US)
            self._last_speed_update = now

    def drive_step(self, angle: float, speed: float, duration: float) -> None:
        _check_duration(duration)
        self._interrupt.clear()  # from here on a stop() cuts this step short, its double tap included
        with self._lock:
            self._ensure_ready()
            target = self._throttle_target(speed)
            if self._needs_double_tap(target):
                self._double_tap()
        if self._interrupt.is_set():
            return  # stopped during the tap: no reverse after it
        self._step(steering_pulse(self.config.steering, angle), target, duration)

    # -- raw pulses, for `carbot calibrate` (which is finding the calibrated range) ----

    def set_steering_pulse(self, pulse_us: int) -> int:
        """Steer by pulse width (only 500-2500 µs enforced); returns the width sent."""
        with self._lock:
            self._ensure_ready()
            self._steer_us = clamp_pulse(pulse_us, MIN_PULSE_US, MAX_PULSE_US)
            self._call(self._pi.set_servo_pulsewidth, self.config.steering.gpio, self._steer_us)
            return self._steer_us

    def drive_pulses(self, throttle_us: int, duration: float) -> int:
        """A step at a raw throttle pulse width (only 500-2500 µs enforced), bounded in
        pigpiod like any step; returns the width sent."""
        _check_duration(duration)
        self._interrupt.clear()
        with self._lock:
            self._ensure_ready()
        pulse = clamp_pulse(throttle_us, MIN_PULSE_US, MAX_PULSE_US)
        self._step(self._steer_us, pulse, duration)
        return pulse

    def _step(self, steer_target: int, target: int, duration: float) -> None:
        """Run a step to these pulse widths, slewing and feeding the deadman until it ends (the caller
        clears `_interrupt` when the step is asked for)."""
        refresh = self.config.refresh_s
        with self._lock:
            self._ensure_ready()
            self._settle()
            self._slew_steering(steer_target, refresh)
            self._slew_throttle(target, refresh)
            self._run(round(duration * 1e6))
        started = self._clock()
        try:
            while not self._interrupt.wait(self._step_wait(started, duration)):
                with self._lock:
                    if self._clock() - started >= duration or self._state != DriveState.MOVING:
                        break
                    self._slew_steering(steer_target, refresh)
                    self._slew_throttle(target, refresh)
                    self._refresh()
            with self._lock:
                if self._state == DriveState.MOVING:
                    if self._interrupt.is_set():
                        self._stop_motion()  # cut short: now, not when the deadman runs out
                    else:
                        self._wait_halted()
        finally:
            self._interrupt.clear()

    def stop(self) -> None:
        self._interrupt.set()
        with self._lock:
            if self._state in (DriveState.MOVING, DriveState.READY, DriveState.ARMING) and self._pi is not None:
                self._stop_motion()

    def close(self) -> None:
        self._interrupt.set()
        with self._lock:
            if self._state == DriveState.CLOSED:
                return
            try:
                if self._desynced or (self._pi is None and self._script_id is not None):
                    self._connect(arm=False)  # a clean conversation to say goodbye on
                if self._pi is not None:
                    self._stop_motion()
                    time.sleep(self.config.off_after_neutral_s)  # let the ESC see neutral before the signal goes
                    self._call(self._pi.set_servo_pulsewidth, self.config.throttle.gpio, 0)
                    self._call(self._pi.set_servo_pulsewidth, self.config.steering.gpio, 0)
                    self._call(self._pi.delete_script, self._script_id)
            except DriveError:
                pass  # pigpiod is gone: the script's deadman has already put the throttle at neutral
            finally:
                self._discard_client()
                self._state = DriveState.CLOSED

    # -- motion ------------------------------------------------------------------------

    def _throttle_target(self, speed: float) -> int:
        cal = self.config.throttle
        pulse = throttle_pulse(cal, speed)
        if cal.is_reverse(pulse) and cal.reverse == "disabled":
            return cal.neutral_us
        return pulse

    def _needs_double_tap(self, target: int) -> bool:
        cal = self.config.throttle
        return cal.reverse == "double_tap" and cal.is_reverse(target) and not self._reverse_armed

    def _double_tap(self) -> None:
        """Brake (a reverse pulse), neutral, and only then reverse: what a forward/brake/reverse ESC wants."""
        cal = self.config.throttle
        self._settle()
        self._throttle_us = cal.reverse_max_us
        self._run(round(cal.brake_s * 1e6))
        self._hold(cal.brake_s)
        self._wait_halted()  # the script ended on neutral
        time.sleep(cal.tap_neutral_s)
        self._reverse_armed = True

    def _hold(self, seconds: float) -> None:
        """Let the running script go on for `seconds`, feeding its deadman."""
        end = self._clock() + seconds
        while (left := end - self._clock()) > 0:
            time.sleep(min(left, self.config.refresh_s))
            self._refresh()

    def _slew_throttle(self, target: int, dt: float) -> None:
        self._throttle_us = slew(self._throttle_us, target, self.config.throttle.slew_us_per_s, dt)
        if self.config.throttle.is_forward(self._throttle_us):
            self._reverse_armed = False  # the ESC is back in forward/brake mode

    def _slew_steering(self, target: int, dt: float | None = None) -> None:
        now = self._clock()
        if dt is None:
            dt = now - self._last_steer_update
        self._steer_us = slew(self._steer_us, target, self.config.steering.slew_us_per_s, dt)
        self._last_steer_update = now

    def _step_wait(self, started: float, duration: float) -> float:
        return max(0.0, min(self.config.refresh_s, duration - (self._clock() - started)))

    def _run(self, step_us: int) -> None:
        """Start MOTION_SCRIPT with the commanded pulses; no motion may be running (_settle)."""
        cfg = self.config
        params = [0] * 10
        params[P_STEER] = self._steer_us
        params[P_THROTTLE] = self._throttle_us
        params[P_REFRESH] = self._refresh_number
        params[P_STEP_US] = step_us
        params[P_ESC_GPIO] = cfg.throttle.gpio
        params[P_STEER_GPIO] = cfg.steering.gpio
        params[P_NEUTRAL] = cfg.throttle.neutral_us
        params[P_TICK_MS] = round(cfg.tick_s * 1000)
        params[P_DEADMAN_US] = round(cfg.deadman_s * 1e6)
        params[P_MARK] = CARBOT_MARK
        self._call(self._pi.run_script, self._script_id, params)
        self._state = DriveState.MOVING
        self._motion_ends = self._clock() + min(step_us / 1e6, cfg.deadman_s) + cfg.call_timeout_s

    def _settle(self) -> None:
        """Before a new motion: the last one ended, at neutral (stopped here if need be)."""
        if self._script_running():
            self._stop_motion()
        self._throttle_us = self.config.throttle.neutral_us

    def _refresh(self) -> None:
        self._refresh_number = (self._refresh_number + 1) & 0x7FFFFFFF
        self._call(self._pi.update_script, self._script_id,
                   [self._steer_us, self._throttle_us, self._refresh_number])
        self._motion_ends = max(self._motion_ends, self._clock() + self.config.deadman_s + self.config.call_timeout_s)

    def _script_running(self) -> bool:
        status, _ = self._call(self._pi.script_status, self._script_id)
        return status in (pigpio.PI_SCRIPT_RUNNING, pigpio.PI_SCRIPT_WAITING)

    def _stop_motion(self) -> None:
        """Neutral now, and the script ended."""
        neutral = self.config.throttle.neutral_us
        # The script may be mid-tick: give it neutral and a spent step, so
        # whatever instruction it runs next can only send neutral.
        self._call(self._pi.update_script, self._script_id, [self._steer_us, neutral, self._refresh_number, 0])
        self._call(self._pi.set_servo_pulsewidth, self.config.throttle.gpio, neutral)
        self._throttle_us = neutral
        self._wait_halted()

    def _wait_halted(self) -> None:
        deadline = self._clock() + 5 * self.config.tick_s + self.config.call_timeout_s
        while self._script_running():
            if self._clock() > deadline:
                self._lose("the motion script does not halt", frozen=True)
            time.sleep(self.config.tick_s / 2)
        self._throttle_us = self.config.throttle.neutral_us
        self._state = DriveState.READY

    # -- the conversation with pigpiod ----------------------------------------------

    def _ensure_ready(self) -> None:
        if self._state == DriveState.CLOSED:
            raise DriveUnavailable("the drive is closed")
        if self._state == DriveState.DISCONNECTED:
            raise DriveUnavailable("the drive is not started")
        if self._desynced:
            self._lose("a call was interrupted mid-reply")
        if self._state == DriveState.PIGPIO_LOST:
            if self._clock() < self._backoff.next_try:
                raise DriveUnavailable(f"pigpio_lost: {self._reason}")
            self._connect(arm=True)

    def _call(self, fn, *args):
        """One pigpio call, bounded by the command socket's timeout."""
        try:
            return fn(*args)
        except (OSError, struct.error) as exc:
            # OSError: timeout, refused, reset. struct.error: a short reply.
            self._lose(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__,
                       frozen=isinstance(exc, TimeoutError))
        except pigpio.error as exc:
            raise DriveError(f"pigpiod refused {fn.__name__}: {exc.value}") from None
        except BaseException:
            self._desynced = True  # e.g. a signal between request and reply: the next reply is stale
            raise

    def _lose(self, reason: str, frozen: bool = False):
        """Lost: nothing moves until a reconnection. `frozen`: pigpiod is there but does not answer,
        or its scripts do not run, so the pulses it emits may be the last ones carbot set: restart it.
        A refused or broken connection is not frozen: pigpiod is gone, and its exit stopped them."""
        self._discard_client()
        if frozen:
            self.restarter.request(reason)
        self._state = DriveState.PIGPIO_LOST
        self._reason = reason
        self._backoff.failed(self._clock())
        raise DriveUnavailable(f"pigpio_lost: {reason}")

    def _connect(self, arm: bool) -> None:
        cfg = self.config
        self._discard_client()
        try:
            self._pi = self._open_client()
        except _Lost as exc:
            self._lose(str(exc), frozen=exc.frozen)
        self._desynced = False
        self._delete_left_scripts()
        self._script_id = self._call(self._pi.store_script, MOTION_SCRIPT.encode())
        deadline = self._clock() + cfg.call_timeout_s
        while self._call(self._pi.script_status, self._script_id)[0] == pigpio.PI_SCRIPT_INITING:
            if self._clock() > deadline:
                self._lose("the motion script stays initialising", frozen=True)
            time.sleep(0.001)
        self._throttle_us = cfg.throttle.neutral_us
        self._call(self._pi.set_servo_pulsewidth, cfg.throttle.gpio, cfg.throttle.neutral_us)
        self._call(self._pi.set_servo_pulsewidth, cfg.steering.gpio, self._steer_us)
        self._reverse_armed = False
        self._backoff.reset()
        if arm:
            self._state = DriveState.ARMING
            time.sleep(cfg.throttle.arm_s)  # the ESC arms only after seeing neutral for a while
        self._state = DriveState.READY

    def _delete_left_scripts(self) -> None:
        """Stop and delete the carbot scripts in pigpiod: ours from before a loss or an
        interrupted call, or those of a carbot that crashed.

        A running one is stopped the safe way, by giving it neutral and a spent
        step so that it sends neutral itself; PROCS or PROCD alone would stop
        it between two instructions and leave its last throttle pulse going.
        """
        left = []
        for script_id in range(MAX_SCRIPTS):
            status, params = self._call(self._pi.script_status, script_id)
            if status >= 0 and params[P_MARK] == CARBOT_MARK:
                if status == pigpio.PI_SCRIPT_RUNNING:
                    self._call(self._pi.update_script, script_id,
                               [params[P_STEER], params[P_NEUTRAL], params[P_REFRESH], 0])
                left.append(script_id)
        deadline = self._clock() + 5 * self.config.tick_s + self.config.call_timeout_s
        for script_id in left:
            while self._call(self._pi.script_status, script_id)[0] == pigpio.PI_SCRIPT_RUNNING:
                if self._clock() > deadline:
                    self._lose("a motion script left in pigpiod does not halt", frozen=True)
                time.sleep(self.config.tick_s / 2)
            self._call(self._pi.delete_script, script_id)
        self._script_id = None

    def _open_client(self):
        """pigpio.pi() in a worker thread, given up after connect_timeout_s."""
        kwargs = {"show_errors": False}
        if self.config.host is not None:
            kwargs["host"] = self.config.host
        if self.config.port is not None:
            kwargs["port"] = self.config.port
        box: dict = {}
        abandoned = threading.Event()

        def connect() -> None:
            pi = pigpio.pi(**kwargs)
            box["pi"] = pi
            if abandoned.is_set() or not pi.connected:
                _discard(pi)  # too late, or failed: close what it opened

        worker = threading.Thread(target=connect, daemon=True, name="pigpio-connect")
        worker.start()
        worker.join(self.config.connect_timeout_s)
        if worker.is_alive():
            abandoned.set()
            raise _Lost(f"pigpiod did not answer a connection within {self.config.connect_timeout_s} s", frozen=True)
        pi = box.get("pi")
        if pi is None or not pi.connected:
            raise _Lost("cannot connect to pigpiod")
        pi.sl.s.settimeout(self.config.call_timeout_s)
        return pi

    def _discard_client(self) -> None:
        if self._pi is not None:
            _discard(self._pi)
            self._pi = None


def _check_duration(duration: float) -> None:
    if not 0 < duration < math.inf:
        raise ValueError(f"a step lasts a finite positive time, not {duration}")


def _discard(pi) -> None:
    """Close a client without waiting on pigpiod: pi.stop() can block or raise on a dead daemon.

    The notification thread is blocked in recv() on its socket; shutting the
    socket down wakes it with end-of-stream, and with `go` cleared it then
    closes the socket and ends quietly. pigpiod frees the notification handle
    when the socket closes, so no NC is sent (its reply would race the close).
    """
    notify = pi._notify
    pi._notify = None
    pi.connected = False
    if notify is not None:
        notify.go = False
        try:
            notify.sl.s.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
    if pi.sl.s is not None:
        pi.sl.s.close()
        pi.sl.s = None
