"""`carbot record OUT.mcap`: every telemetry key on the network into an MCAP file, and the swarm as Foxglove draws it.

Each key `carbot/<car>/<topic>` becomes a channel of that name holding the
decoded message as JSON (the schema `carbot.<topic>` of
carbot/telemetry/schemas.py): what `carbot replay` reads. Beside them, the
swarm in the room frame in Foxglove's own schemas, protobuf-encoded
(carbot.telemetry.foxglove_scene: /tf, /lidar, /swarm, /room, /log), so that
one 3D panel draws the room, every car and every scan. Messages are stamped
with the time they arrived (log_time = publish_time, unix ns); the carbot
channels carry the car's per-key sequence number (MCAP `sequence`). A message
that does not decode, or not to its schema, is skipped and counted.

Written with the `mcap` package's Writer, not foxglove-sdk's: docs/telemetry.md
("Which MCAP writer") has the measurements.

The recording survives its recorder: at least every `FLUSH_INTERVAL_S` the
chunk in progress is closed and written, followed by a provisional end (a
DataEnd, a Footer without summary, the magic) that the next write overwrites.
So the file is at every moment a complete MCAP without an index, which the
plain `mcap` reader reads in full: a SIGKILL loses at most the last second. A
failed write (ENOSPC, EIO...) cuts the file back to the last complete chunk,
puts the provisional end there, and ends the recording with one line saying
why (exit 1). A normal end writes the full summary and index.
"""

from __future__ import annotations

import argparse
import errno
import json
import logging
import queue
import sys
import time
from collections.abc import Callable
from typing import BinaryIO

from carbot import extras
from carbot.errors import UserError
from carbot.telemetry import codec, laptop
from carbot.telemetry.schemas import SCHEMAS

log = logging.getLogger(__name__)

FLUSH_INTERVAL_S = 1.0  # the longest a received message waits in memory before it is in the file
EXIT_FAILED = 1  # the recording was cut short by the machine (disk full, I/O error); 2 is for the user's mistakes


def register(sub) -> None:
    p = sub.add_parser("record", help="record every car's telemetry into an MCAP file (Foxglove can open it)",
                       description="Subscribe to carbot/** and write each message as JSON into OUT.mcap, and the "
                                   "swarm in Foxglove's schemas (room frame: transforms, scans, cars, walls, "
                                   "state changes). What was received is in the file within "
                                   f"{FLUSH_INTERVAL_S:g} s, readable even if the recorder is killed.")
    p.add_argument("out", metavar="OUT.mcap", help="the file to write (replaced)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds (default: until ^C)")
    laptop.add_arguments(p)
    p.set_defaults(run=run)


def _open_output(path: str) -> BinaryIO:
    """The file, unbuffered: the recorder buffers itself and must know what reached the OS (tests wrap this)."""
    return open(path, "wb", buffering=0)  # noqa: SIM115 (closed by run's `with`)


def run(args: argparse.Namespace) -> int:
    extras.require("mcap", "carbot record")
    extras.require("foxglove", "carbot record")
    extras.require("jsonschema", "carbot record")
    extras.require("zenoh", "carbot record")
    from carbot.telemetry.session import open_session, sequence_of

    config, source = laptop.config_from(args)
    try:
        out = _open_output(args.out)
    except OSError as exc:
        raise UserError(f"{args.out}: cannot write ({exc.strerror or exc})") from None
    arrived: queue.SimpleQueue[tuple[str, bytes, int, int]] = queue.SimpleQueue()
    recorder: Recorder | None = None
    with out:
        session = open_session(config, source)
        started = time.monotonic()
        try:
            recorder = Recorder(out)
            # zenoh's threads only enqueue; the file is written here, on one thread
            session.declare_subscriber("carbot/*/*", lambda s: arrived.put(
                (str(s.key_expr), s.payload.to_bytes(), time.time_ns(), sequence_of(s) or 0)))
            end = None if args.duration is None else started + args.duration
            try:
                while end is None or time.monotonic() < end:
                    try:
                        recorder.add(*arrived.get(timeout=min(0.2, recorder.due())))
                    except queue.Empty:
                        pass
                    recorder.tick()
            except KeyboardInterrupt:
                recorder.finish()
                raise
            recorder.finish()
        except OSError as exc:  # the disk, not carbot: one line, what was written stays readable
            print(_failure_line(args.out, exc, recorder, time.monotonic() - started), file=sys.stderr)
            return EXIT_FAILED
        finally:
            session.close()
    print(f"carbot record: {recorder.written} messages on {len(recorder.channels)} channels into {args.out}"
          + (f", {recorder.skipped} undecodable skipped" if recorder.skipped else ""))
    return 0


def _failure_line(path: str, exc: OSError, recorder: Recorder | None, seconds: float) -> str:
    why = "disk full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else f"write failed ({exc.strerror or exc})"
    if recorder is None:  # not even the header
        return f"carbot record: {path}: {why} after {seconds:.1f} s; nothing was written"
    held = ("the file holds what was written" if recorder.salvage() else
            "the file holds what was written up to its last complete chunk but no end (read it as a stream)")
    return f"carbot record: {path}: {why} after {seconds:.1f} s ({recorder.saved} messages written); {held}"


_MAGIC = b"\x89MCAP0\r\n"


def _provisional_end() -> bytes:
    """DataEnd, a Footer saying "no summary", the magic: what makes the file complete until the next chunk."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import DataEnd, Footer

    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + _MAGIC


def _write_all(out: BinaryIO, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = out.write(view)
        if not n:  # a raw file may write less than asked; nothing at all is an error of its own
            raise OSError(errno.EIO, "write made no progress")
        view = view[n:]


class _Committed:
    """The stream the mcap Writer writes into: kept in memory until `commit` puts it into the file.

    `end` is the offset where the file's real content ends and its
    provisional end begins; `tell` is what the Writer has written (its chunk
    offsets are file offsets).
    """

    def __init__(self, out: BinaryIO):
        self._out = out
        self._pending = bytearray()
        self._trailer = _provisional_end()
        self.end = 0

    def write(self, data: bytes) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self.end + len(self._pending)

    def flush(self) -> None:
        """The Writer's flush: nothing; the recorder commits when it chooses."""

    def commit(self, final: bool = False) -> None:
        """What the Writer wrote, followed (unless final) by the provisional end, in one write at `end`."""
        self._out.seek(self.end)
        _write_all(self._out, bytes(self._pending) + (b"" if final else self._trailer))
        if final:
            self._out.truncate()
        self._out.flush()
        self.end += len(self._pending)
        self._pending.clear()

    def salvage(self) -> bool:
        """After a failed commit: the file cut back to `end`, the provisional end there. False if that failed too.

        The provisional end overwrites bytes the file already had (the
        previous one was there), so on a full disk it needs no new space.
        """
        self._pending.clear()
        try:
            self._out.truncate(self.end)
            self._out.seek(self.end)
            _write_all(self._out, self._trailer)
            self._out.flush()
        except OSError:
            return False
        return True


class Recorder:
    """Decoded telemetry into an MCAP writer; channels and schemas registered on first use.

    `add` only fills memory; `tick` (call it at least every `due()` seconds)
    closes the chunk and writes it once `flush_interval` has passed; `finish`
    writes the rest and the summary. The file writes (`tick`, `flush`,
    `finish`, and the header in the constructor) raise OSError; then
    `salvage()` leaves the file readable with the `saved` messages.
    """

    def __init__(self, out: BinaryIO, flush_interval: float = FLUSH_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic):
        from mcap.writer import Writer

        from carbot.telemetry.foxglove_scene import SwarmScene

        self._scene = SwarmScene()
        self._stream = _Committed(out)
        self._writer = Writer(self._stream)  # type: ignore[arg-type] (a stream: write, tell, flush)
        self._writer.start(profile="", library="carbot")
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.written = 0   # messages given to the writer
        self.saved = 0     # of which in the file
        self.skipped = 0
        self.flush_interval = flush_interval
        self._clock = clock
        self._stream.commit()  # an empty recording is already a readable file
        self._flushed = clock()


    def add(self, key: str, payload: bytes, time_ns: int, sequence: int = 0) -> None:
        """One sample; `sequence` is the car's per-key number (MCAP keeps its low 32 bits)."""
        parts = key.split("/")
        if len(parts) != 3 or parts[2] not in codec.TOPICS:
            return  # commands are not telemetry
        car, topic = parts[1], parts[2]
        from carbot.telemetry.valid import valid  # jsonschema: the laptop's, not the car's (run checked it)

        try:
            message = valid(topic, payload)
            data = _json(message)  # before anything is written: NaN or inf in a float32 array has no JSON
        except ValueError as exc:
            self.skipped += 1
            log.warning("%s: undecodable, skipped (%s)", key, exc)
            return
        sequence %= 2**32
        self._write(key, f"carbot.{topic}", "jsonschema", json.dumps(SCHEMAS[topic]).encode(), "json", data,
                    time_ns, sequence)
        for channel, drawn in self._scene.update(car, topic, message, time_ns):
            schema = type(drawn).get_schema()  # foxglove.<Name>, protobuf, its FileDescriptorSet
            self._write(channel, schema.name, schema.encoding, schema.data, "protobuf", drawn.encode(), time_ns, 0)

    def due(self) -> float:
        """Seconds until `tick` writes the next chunk (0 when it is due)."""
        return max(0.0, self._flushed + self.flush_interval - self._clock())

    def tick(self) -> None:
        """Write what arrived since the last write, if `flush_interval` has passed."""
        if self._clock() - self._flushed >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and write it, with the provisional end after it."""
        self._writer.flush()
        self._stream.commit()
        self.saved = self.written
        self._flushed = self._clock()

    def finish(self) -> None:
        """The last chunk, then the summary and the index: the file's real end.

        (The chunk first, with its provisional end: if the summary does not
        fit on the disk, salvage keeps the chunk.)
        """
        self.flush()
        self._writer.finish()
        self._stream.commit(final=True)
        self.saved = self.written

    def salvage(self) -> bool:
        """After an OSError from the file: keep it readable (see _Committed.salvage); the writer is done."""
        return self._stream.salvage()

    def _write(self, channel: str, schema_name: str, schema_encoding: str, schema: bytes, encoding: str,
               data: bytes, time_ns: int, sequence: int) -> None:
        if schema_name not in self._schemas:
            self._schemas[schema_name] = self._writer.register_schema(
                name=schema_name, encoding=schema_encoding, data=schema)
        if channel not in self.channels:
            self.channels[channel] = self._writer.register_channel(
                topic=channel, message_encoding=encoding, schema_id=self._schemas[schema_name])
        self._writer.add_message(self.channels[channel], log_time=time_ns, publish_time=time_ns, data=data,
                                 sequence=sequence)
        self.written += 1


def _json(message: dict) -> bytes:
    return json.dumps(message, allow_nan=False, separators=(",", ":")).encode()

