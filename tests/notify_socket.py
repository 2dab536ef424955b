"""A stand-in for systemd's notification socket, to test what a service tells the manager.

It reads datagrams as systemd does: a datagram of 4096 bytes or more, or one
holding a NUL, is dropped whole (kept in `rejected`); the rest is split into
newline-separated KEY=VALUE lines, lines without '=' are ignored, and the
first line of a key wins. Every message keeps its receive time
(time.monotonic()) and the sender's pid (from SCM_CREDENTIALS, which systemd
checks for NotifyAccess=main). Unknown keys are kept, as systemd ignores them
without complaint.

    with FakeNotifySocket(watchdog_usec=2_000_000) as fake:
        child = subprocess.Popen(cmd, env={**os.environ, **fake.env()})
        assert fake.wait_for(lambda m: m.ready, timeout=5)
"""

from __future__ import annotations

import os
import socket
import struct
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Self

NOTIFY_BUFFER_MAX = 4096  # PIPE_BUF: systemd's receive buffer; a datagram filling it is refused
_UCRED = struct.Struct("iII")  # struct ucred: pid, uid, gid


@dataclass(frozen=True)
class Message:
    t: float  # time.monotonic() when it was received
    pid: int | None  # the sender, or None if the kernel sent no credentials
    fields: dict[str, str]

    @property
    def ready(self) -> bool:
        return self.fields.get("READY") == "1"

    @property
    def stopping(self) -> bool:
        return self.fields.get("STOPPING") == "1"

    @property
    def watchdog(self) -> bool:
        """A ping that resets the watchdog timer (WATCHDOG=1)."""
        return self.fields.get("WATCHDOG") == "1"

    @property
    def watchdog_trigger(self) -> bool:
        """A request to treat the watchdog as expired now (WATCHDOG=trigger)."""
        return self.fields.get("WATCHDOG") == "trigger"

    @property
    def status(self) -> str | None:
        return self.fields.get("STATUS")


def parse(data: bytes) -> dict[str, str]:
    """KEY=VALUE lines as systemd reads them: lines without '=' are skipped, the first of a key wins."""
    fields: dict[str, str] = {}
    for line in data.decode("utf-8", errors="replace").split("\n"):
        key, sep, value = line.partition("=")
        if sep and key not in fields:
            fields[key] = value
    return fields


class FakeNotifySocket:
    """A bound AF_UNIX datagram socket with a reader thread collecting every Message."""

    def __init__(self, watchdog_usec: int | None = 2_000_000, abstract: bool = False):
        self.watchdog_usec = watchdog_usec
        self._abstract = abstract
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._messages: list[Message] = []
        self._rejected: list[bytes] = []
        self._stop = threading.Event()

    def __enter__(self) -> Self:
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_PASSCRED, 1)
        if self._abstract:
            self._sock.bind(f"\0carbot-test-notify-{os.getpid()}-{id(self)}")
            self._dir = None
        else:
            self._dir = tempfile.TemporaryDirectory(prefix="carbot-notify-")  # short: sun_path holds 108 bytes
            self._sock.bind(os.path.join(self._dir.name, "notify"))
        self._sock.settimeout(0.05)  # how soon the reader notices it should stop
        self._reader = threading.Thread(target=self._read, name="fake-notify-socket", daemon=True)
        self._reader.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._reader.join()
        self._sock.close()
        if self._dir is not None:
            self._dir.cleanup()

    @property
    def address(self) -> str:
        """NOTIFY_SOCKET's value: the path, or '@name' for an abstract socket."""
        name = self._sock.getsockname()
        if isinstance(name, bytes):  # Python returns abstract names as bytes
            return "@" + name[1:].decode()
        return name

    def env(self, watchdog_pid: int | None = None) -> dict[str, str]:
        """The variables systemd gives the service. WATCHDOG_PID only if given: a child's pid is not known before it starts."""
        env = {"NOTIFY_SOCKET": self.address}
        if self.watchdog_usec:
            env["WATCHDOG_USEC"] = str(self.watchdog_usec)
            if watchdog_pid is not None:
                env["WATCHDOG_PID"] = str(watchdog_pid)
        return env

    @property
    def messages(self) -> list[Message]:
        with self._lock:
            return list(self._messages)

    @property
    def rejected(self) -> list[bytes]:
        """Datagrams systemd would have dropped whole."""
        with self._lock:
            return list(self._rejected)

    def pings(self) -> list[float]:
        """Receive times of the WATCHDOG=1 messages."""
        return [m.t for m in self.messages if m.watchdog]

    def wait_for(self, predicate: Callable[[Message], bool], timeout: float) -> Message | None:
        """The first message so far or within `timeout` s that satisfies `predicate`; None if none does."""
        deadline = time.monotonic() + timeout
        seen = 0
        with self._arrived:
            while True:
                for message in self._messages[seen:]:
                    if predicate(message):
                        return message
                seen = len(self._messages)
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._arrived.wait(left)

    def _read(self) -> None:
        ancillary = socket.CMSG_SPACE(_UCRED.size)
        while not self._stop.is_set():
            try:
                data, ancdata, flags, _ = self._sock.recvmsg(NOTIFY_BUFFER_MAX, ancillary)
            except TimeoutError:
                continue
            t = time.monotonic()
            pid = None
            for level, kind, payload in ancdata:
                if level == socket.SOL_SOCKET and kind == socket.SCM_CREDENTIALS:
                    pid = _UCRED.unpack(payload[: _UCRED.size])[0]
            with self._arrived:
                if len(data) >= NOTIFY_BUFFER_MAX or flags & socket.MSG_TRUNC or b"\0" in data:
                    self._rejected.append(data)
                else:
                    self._messages.append(Message(t, pid, parse(data)))
                self._arrived.notify_all()
