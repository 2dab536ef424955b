"""A fake pigpiod: pigpio's socket protocol on a TCP port, for tests and dry runs.

What the real daemon does and this fake copies (pigpio.c, pthSocketThreadHandler
and myDoCommand): every request is 16 bytes, four little-endian uint32
(cmd, p1, p2, p3); when p3 is not zero, p3 bytes of extension follow. The
reply is the same 16 bytes with the fourth word replaced by the result
(negative = error); PROCP's reply is followed by 44 bytes (run state and
p0-p9). `pigpio.pi()` opens two connections: commands, then notifications,
on which it sends BR1 and NOIB; NOIB turns that socket into the handle's
in-band notification stream.

Commands implemented: the ones carbot and the pigpio client's connect and
stop use: MODES MODEG SERVO GPW BR1 TICK HWVER PIGPV NOIB NB NC and the script
commands PROC PROCR PROCU PROCP PROCS PROCD (scripts: carbot.fakes.pigpio_script).
Any other command answers PI_UNKNOWN_COMMAND, which real pigpiod would not:
a test that needs one must add it here, faithfully.

Servo pulses are recorded per GPIO with their monotonic time, and the daemon
can be told to misbehave: `hang()` (accepts, reads, never answers),
`freeze()` (also stops running scripts, as a SIGSTOPped pigpiod would — the
last pulse keeps going, because on a Pi the DMA engine makes the pulses),
`refuse()` (no new connections), `drop()` (closes every client connection),
and `crash()` (drops everyone and refuses; pulses stop and scripts vanish as
when pigpiod exits), undone by `resume()`, `accept()` and `restart()`.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from dataclasses import dataclass
from functools import partial

from carbot.fakes import pigpio_script
from carbot.fakes.pigpio_script import Script, ScriptError

# Socket commands (pigpio.h / pigpio.py _PI_CMD_*).
MODES, MODEG, SERVO, BR1, TICK, HWVER, NB, NC = 0, 1, 8, 10, 16, 17, 19, 21
PIGPV, PROC, PROCD, PROCR, PROCS, PROCP, MICS, MILS = 26, 38, 39, 40, 41, 45, 46, 47
GPW, NOIB, PROCU = 84, 99, 117

# Error codes (pigpio.h).
PI_BAD_USER_GPIO = -2
PI_BAD_GPIO = -3
PI_BAD_MODE = -4
PI_BAD_PULSEWIDTH = -7
PI_BAD_HANDLE = -25
PI_BAD_SCRIPT_ID = -48
PI_NO_SCRIPT_ROOM = -57
PI_TOO_MANY_PARAM = -61
PI_NOT_HALTED = -62
PI_BAD_MICS_DELAY = -64
PI_BAD_MILS_DELAY = -65
PI_UNKNOWN_COMMAND = -88
PI_NOT_SERVO_GPIO = -93

MAX_SCRIPTS = 32
MAX_USER_GPIO = 31
MAX_GPIO = 53
MAX_EXTENSION = 65536  # pigpiod closes a connection whose extension does not fit its buffer
MODE_OUTPUT = 1
HARDWARE_REVISION = 0xA02082  # a Pi 3 B
PIGPIO_VERSION = 79


@dataclass(frozen=True)
class PulseChange:
    """GPIO `gpio` started emitting `width` µs pulses (0 = off) at monotonic time `t`."""
    t: float
    gpio: int
    width: int


class FakePigpiod:
    """A pigpiod on 127.0.0.1 (port 0 picks a free one); use as a context manager."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, on_change=None):
        self.host = host
        self._on_change = on_change  # called with each PulseChange, under the fake's lock
        self._requested_port = port
        self.port = port
        self._lock = threading.RLock()
        self._answering = threading.Event()  # cleared by hang(): requests are read, never answered
        self._answering.set()
        self._scripts_may_run = threading.Event()  # cleared by freeze()
        self._scripts_may_run.set()
        self._shutdown = threading.Event()
        self._listener: socket.socket | None = None
        self._clients: set[socket.socket] = set()
        self._notify_handles: dict[int, socket.socket] = {}
        self._next_handle = 0
        # Each run of the daemon: crash() starts another, and a command of a run that has ended (read
        # before the crash, or from one of its scripts) changes no pulse: an exited pigpiod does nothing.
        self._run = object()
        self._reset_gpio()
        self.changes: list[PulseChange] = []
        self.accepted: list[float] = []  # monotonic times of accepted connections

    # -- lifecycle and fault injection ------------------------------------------------

    def start(self) -> FakePigpiod:
        self._listen()
        return self

    def close(self) -> None:
        self._shutdown.set()
        self._answering.set()
        self._scripts_may_run.set()
        self.refuse()
        self.drop()
        for script in list(self._scripts.values()):
            script.delete()
        self._scripts.clear()

    def __enter__(self) -> FakePigpiod:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def hang(self) -> None:
        """Keep connections open and read requests, but answer nothing (a wedged socket thread)."""
        self._answering.clear()

    def freeze(self) -> None:
        """Hang, and stop running scripts too (pigpiod SIGSTOPped): the last pulses go on."""
        self.hang()
        self._scripts_may_run.clear()

    def resume(self) -> None:
        """Undo hang() and freeze(): held requests are answered, scripts go on."""
        self._scripts_may_run.set()
        self._answering.set()

    def refuse(self) -> None:
        """Stop listening: new connections are refused."""
        with self._lock:
            listener, self._listener = self._listener, None
        if listener is not None:
            # close() alone leaves the socket listening while _accept_loop's thread is blocked in
            # accept() on it (the kernel keeps it for the call): it would take one more connection,
            # and hold the port against accept(). shutdown() ends the listening and that accept().
            _hang_up(listener)

    def accept(self) -> None:
        """Listen again (on the same port) after refuse()."""
        self._listen()

    def drop(self) -> None:
        """Close every client connection, as a restarting pigpiod would."""
        with self._lock:
            clients, self._clients = set(self._clients), set()
            self._notify_handles.clear()
        for sock in clients:
            _hang_up(sock)

    def crash(self) -> None:
        """pigpiod exits: connections drop, new ones are refused, pulses stop, scripts are gone."""
        self.refuse()
        self.drop()
        with self._lock:
            self._run = object()
            scripts = list(self._scripts.values())
            self._scripts = {}
            for gpio, width in self._servo.items():
                if width:
                    self._record(gpio, 0)
            self._reset_gpio()
        for script in scripts:
            script.kill()

    def restart(self) -> None:
        """pigpiod starts again after crash(): fresh state, same port."""
        self.accept()

    # -- what the tests look at -------------------------------------------------------

    def pulse(self, gpio: int) -> int:
        """The pulse width now emitted on `gpio` (0 = off)."""
        with self._lock:
            return self._servo.get(gpio, 0)

    def history(self, gpio: int) -> list[PulseChange]:
        with self._lock:
            return [c for c in self.changes if c.gpio == gpio]

    def wait_for(self, condition, timeout: float) -> bool:
        return wait_until(condition, timeout)

    def connection_count(self) -> int:
        """Open client connections (a pigpio.pi() makes two)."""
        with self._lock:
            return len(self._clients)

    def notification_count(self) -> int:
        """Open in-band notification streams (NOIB)."""
        with self._lock:
            return len(self._notify_handles)

    def script_count(self) -> int:
        with self._lock:
            return len(self._scripts)

    # -- the socket side ----------------------------------------------------------------

    def _reset_gpio(self) -> None:
        self._servo: dict[int, int] = {}
        self._modes: dict[int, int] = {}
        self._scripts: dict[int, Script] = {}

    def _listen(self) -> None:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((self.host, self.port or self._requested_port))
        listener.listen(16)
        self.port = listener.getsockname()[1]
        with self._lock:
            self._listener = listener
        self._spawn(self._accept_loop, listener)

    def _spawn(self, target, *args) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True, name="fake-pigpiod")
        thread.start()

    def _accept_loop(self, listener: socket.socket) -> None:
        while True:
            try:
                sock, _ = listener.accept()
            except OSError:
                return  # listener closed (refuse, crash, close)
            with self._lock:
                self._clients.add(sock)
                self.accepted.append(time.monotonic())
                run = self._run
            self._spawn(self._serve, sock, run)

    def _serve(self, sock: socket.socket, run: object) -> None:
        try:
            while True:
                request = _recv_exactly(sock, 16)
                if request is None:
                    return
                cmd, p1, p2, p3 = struct.unpack("<4I", request)
                if p3 >= MAX_EXTENSION:
                    return  # pigpiod: "ext too large", closes the socket
                ext = _recv_exactly(sock, p3) if p3 else b""
                if ext is None:
                    return
                self._answering.wait()
                if self._shutdown.is_set():
                    return
                with self._lock:
                    if sock not in self._clients:
                        return  # dropped while the request was held
                    # NC on an in-band handle ends its stream: pigpiod closes that socket.
                    closing = cmd == NC and self._notify_handles.get(p1) is sock
                result, payload = self._dispatch(sock, cmd, p1, p2, ext, run)
                sock.sendall(struct.pack("<3Ii", cmd, p1, p2, result) + payload)
                if closing:
                    return
        except OSError:
            return
        finally:
            with self._lock:
                self._clients.discard(sock)
                for handle, s in list(self._notify_handles.items()):
                    if s is sock:
                        del self._notify_handles[handle]
            sock.close()

    def _dispatch(self, sock: socket.socket, cmd: int, p1: int, p2: int, ext: bytes,
                  run: object) -> tuple[int, bytes]:
        if cmd == NOIB:
            with self._lock:
                handle = self._next_handle
                self._next_handle += 1
                self._notify_handles[handle] = sock
            return handle, b""
        if cmd == NC:
            with self._lock:
                return (0 if self._notify_handles.pop(p1, None) else PI_BAD_HANDLE), b""
        if cmd == NB:
            return (0 if p1 in self._notify_handles else PI_BAD_HANDLE), b""
        if cmd == PROC:
            return self._store_script(ext.split(b"\0", 1)[0].decode("latin-1"), run), b""
        if cmd in (PROCR, PROCU):
            return self._run_or_update(cmd, p1, ext), b""
        if cmd == PROCP:
            return self._script_status(p1)
        if cmd in (PROCS, PROCD):
            return self._stop_script(p1, delete=cmd == PROCD), b""
        return self.do_command(cmd, p1, p2, run), b""

    def do_command(self, cmd: int, p1: int, p2: int, run: object) -> int:
        """The commands a client or a script of the daemon's `run` can issue that need no extension."""
        if cmd == SERVO:
            return self._set_servo(p1, p2, run)
        if cmd == GPW:
            with self._lock:
                if p1 > MAX_USER_GPIO:
                    return PI_BAD_USER_GPIO
                if p1 not in self._servo:
                    return PI_NOT_SERVO_GPIO
                return self._servo[p1]
        if cmd == MODES:
            if p1 > MAX_GPIO:
                return PI_BAD_GPIO
            if p2 > 7:
                return PI_BAD_MODE
            with self._lock:
                if run is self._run:
                    self._modes[p1] = p2
            return 0
        if cmd == MODEG:
            if p1 > MAX_GPIO:
                return PI_BAD_GPIO
            with self._lock:
                return self._modes.get(p1, 0)
        if cmd == BR1:
            return 0  # all inputs low
        if cmd == TICK:
            return _int32(int(time.monotonic() * 1e6))
        if cmd == HWVER:
            return HARDWARE_REVISION
        if cmd == PIGPV:
            return PIGPIO_VERSION
        if cmd in (MILS, MICS):
            micros = p1 * 1000 if cmd == MILS else p1
            if (cmd == MILS and p1 > 60000) or (cmd == MICS and p1 > 1000000):
                return PI_BAD_MILS_DELAY if cmd == MILS else PI_BAD_MICS_DELAY
            self._shutdown.wait(micros / 1e6)  # only the fake's own shutdown cuts a delay short
            return 0
        return PI_UNKNOWN_COMMAND

    def _set_servo(self, gpio: int, width: int, run: object) -> int:
        # gpioServo: user GPIO only, 0 (off) or 500-2500 µs.
        if gpio > MAX_USER_GPIO:
            return PI_BAD_USER_GPIO
        if width != 0 and not 500 <= width <= 2500:
            return PI_BAD_PULSEWIDTH
        with self._lock:
            if run is not self._run:
                return 0  # no one is left to read the reply
            if width:
                self._modes[gpio] = MODE_OUTPUT
            if self._servo.get(gpio, 0) != width:
                self._record(gpio, width)
            self._servo[gpio] = width
        return 0

    def _record(self, gpio: int, width: int) -> None:
        change = PulseChange(time.monotonic(), gpio, width)
        self.changes.append(change)
        if self._on_change is not None:
            self._on_change(change)

    # -- scripts (gpioStoreScript and friends) ----------------------------------------

    def _store_script(self, text: str, run: object) -> int:
        with self._lock:
            free = [i for i in range(MAX_SCRIPTS) if i not in self._scripts]
            if not free:
                return PI_NO_SCRIPT_ROOM
            try:
                instrs = pigpio_script.parse(text)
            except ScriptError as exc:
                return exc.code
            self._scripts[free[0]] = Script(instrs, partial(self.do_command, run=run), self._scripts_may_run)
            return free[0]

    def _run_or_update(self, cmd: int, script_id: int, ext: bytes) -> int:
        count = len(ext) // 4
        if count > pigpio_script.MAX_PARAMS:
            return PI_TOO_MANY_PARAM
        params = list(struct.unpack(f"<{count}I", ext[:count * 4]))
        with self._lock:
            script = self._scripts.get(script_id)
        if script is None:
            return PI_BAD_SCRIPT_ID
        if cmd == PROCU:
            script.update(params)
            return 0
        return 0 if script.run(params) else PI_NOT_HALTED

    def _script_status(self, script_id: int) -> tuple[int, bytes]:
        with self._lock:
            script = self._scripts.get(script_id)
        if script is None:
            return PI_BAD_SCRIPT_ID, b""
        payload = struct.pack("<11i", script.state, *script.params)
        return len(payload), payload

    def _stop_script(self, script_id: int, delete: bool) -> int:
        with self._lock:
            script = self._scripts.pop(script_id, None) if delete else self._scripts.get(script_id)
        if script is None:
            return PI_BAD_SCRIPT_ID
        if delete:
            script.delete()
        else:
            script.stop()
        return 0


def wait_until(condition, timeout: float) -> bool:
    """Poll `condition()` until true or `timeout` seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.002)
    return True


def _hang_up(sock: socket.socket) -> None:
    """Shut a socket down (waking any thread blocked on it), then close it."""
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    sock.close()


def _int32(value: int) -> int:
    value &= 0xFFFFFFFF
    return value - (1 << 32) if value & 0x80000000 else value


def _recv_exactly(sock: socket.socket, count: int) -> bytes | None:
    """recv(MSG_WAITALL) as pigpiod does; None when the peer has gone."""
    data = b""
    while len(data) < count:
        chunk = sock.recv(count - len(data))
        if not chunk:
            return None
        data += chunk
    return data
