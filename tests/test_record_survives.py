"""`carbot record` survives its recorder: a chunk and a provisional end every second, a full disk ends it cleanly.

Read back with the plain `mcap` reader only: `make_reader(file).iter_messages()`
for a file that ends (every commit leaves one), and the reader on a
non-seekable stream in file order (`log_time_order=False`, which yields chunk
by chunk instead of sorting everything first) up to the first error for a file
cut anywhere.
"""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from telemetry_messages import messages
from zenoh_helpers import free_endpoint, loopback

from carbot import cli
from carbot.telemetry import codec, open_telemetry, record

ROOT = Path(__file__).resolve().parents[1]
MAGIC = b"\x89MCAP0\r\n"
PROVISIONAL_END = len(record._provisional_end())


class _NonSeekable(io.RawIOBase):
    """A file read as a pipe would be: make_reader then picks its NonSeekingReader."""

    def __init__(self, data: bytes):
        self._data = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        return self._data.readinto(b)


def read_complete(data: bytes) -> list:
    """The plain reader, as anyone would call it, on a file that must be whole."""
    return [(channel.topic, message) for _, channel, message in make_reader(io.BytesIO(data)).iter_messages()]


def read_stream(data: bytes) -> tuple[list, str | None]:
    """The plain reader on a non-seekable stream in file order: the messages up to the first error, and it."""
    got = []
    try:
        for _, channel, message in make_reader(io.BufferedReader(_NonSeekable(data))).iter_messages(
                log_time_order=False):
            got.append((channel.topic, message))
    except Exception as exc:  # noqa: BLE001 (a cut file ends in EndOfFile, a zstd or struct error: all mean "cut")
        return got, type(exc).__name__
    return got, None


class FakeClock:
    def __init__(self):
        self.start = self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _feed(recorder: record.Recorder, clock: FakeClock, ticks: int, t0_ns: int = 1_765_000_000_000_000_000,
          after_tick=lambda: None) -> None:
    """A car at 10 Hz: state (and so /log), scan (and so /lidar), control each tick."""
    state, scan, control = (codec.encode(t, messages()[t]) for t in ("state", "scan", "control"))
    for i in range(ticks):
        t = t0_ns + i * 100_000_000
        recorder.add("carbot/car1/state", state, t, i)
        recorder.add("carbot/car1/scan", scan, t, i)
        recorder.add("carbot/car1/control", control, t, i)
        clock.now = clock.start + (i + 1) / 10   # (not += 0.1: ten of those are not 1.0)
        recorder.tick()
        after_tick()


def test_every_write_leaves_a_file_the_plain_reader_reads_whole(tmp_path):
    path = tmp_path / "run.mcap"
    clock = FakeClock()
    snapshots: list[tuple[bytes, int]] = []
    with open(path, "wb", buffering=0) as out:
        recorder = record.Recorder(out, flush_interval=1.0, clock=clock)

        def snapshot():  # what a SIGKILL now would leave
            data = path.read_bytes()
            if not snapshots or snapshots[-1][0] != data:
                snapshots.append((data, recorder.saved))

        snapshot()
        _feed(recorder, clock, 45, after_tick=snapshot)
        assert 0 < recorder.written - recorder.saved <= 5 * 10  # at most the last second (5 messages a tick) waits
        recorder.finish()
    assert [saved for _, saved in snapshots] == [0, 50, 100, 150, 200]   # 4.5 s of data: a chunk each second
    assert read_complete(snapshots[0][0]) == []   # the header and the provisional end: an empty recording
    for data, saved in snapshots[1:]:
        assert data.endswith(MAGIC)
        got = read_complete(data)
        assert len(got) == saved
        carbot = {f"carbot/car1/{t}" for t in ("state", "scan", "control")}
        assert {topic for topic, _ in got} == carbot | {"/lidar", "/log"}
        assert read_stream(data) == (got, None)
    final = read_complete(path.read_bytes())
    assert len(final) == recorder.written == 45 * 5
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()   # a normal end has the full index
    assert summary is not None and len(summary.chunk_indexes) == 5 and summary.statistics.message_count == 225


def test_a_file_cut_anywhere_keeps_its_complete_chunks(tmp_path):
    """A SIGKILL in the middle of a write: the chunks before the cut are read, then the reader stops at the cut."""
    path = tmp_path / "run.mcap"
    clock = FakeClock()
    ends: list[tuple[int, int]] = []   # (end of the file's content, messages up to there) after each write
    with open(path, "wb", buffering=0) as out:
        recorder = record.Recorder(out, flush_interval=1.0, clock=clock)

        def mark():
            size = path.stat().st_size - PROVISIONAL_END
            if not ends or ends[-1][0] != size:
                ends.append((size, recorder.saved))

        _feed(recorder, clock, 35, after_tick=mark)
    data = path.read_bytes()   # no finish: the file of a recorder killed after 3.5 s
    assert [saved for _, saved in ends] == [0, 50, 100, 150]   # a chunk of 10 ticks each second
    for cut in range(ends[0][0], len(data), 211):
        got, error = read_stream(data[:cut])
        whole = max(saved for end, saved in ends if end <= cut)
        assert whole <= len(got) <= ends[-1][1], cut
        assert error is not None, cut   # and the reader says the file is cut


class FullDisk(io.RawIOBase):
    """A file on a disk with room for `capacity` bytes: a write past it is cut short there, the next one fails."""

    def __init__(self, raw, capacity: int):
        self._raw = raw
        self.capacity = capacity
        self.refused = 0

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def write(self, b) -> int:
        room = self.capacity - self._raw.tell()
        if len(b) > room:
            if room <= 0:
                self.refused += 1
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self._raw.write(bytes(b)[:room])
        return self._raw.write(b)

    def seek(self, offset, whence=0) -> int:
        return self._raw.seek(offset, whence)

    def tell(self) -> int:
        return self._raw.tell()

    def truncate(self, size=None) -> int:
        return self._raw.truncate(size)

    def flush(self) -> None:
        self._raw.flush()

    def close(self) -> None:
        super().close()   # (flushes)
        self._raw.close()


def test_a_full_disk_leaves_what_was_written_readable(tmp_path):
    path = tmp_path / "run.mcap"
    clock = FakeClock()
    with FullDisk(open(path, "wb", buffering=0), capacity=60_000) as out:
        recorder = record.Recorder(out, flush_interval=1.0, clock=clock)
        with pytest.raises(OSError) as failed:
            _feed(recorder, clock, 1000)
        assert failed.value.errno == errno.ENOSPC and out.refused == 1
        assert recorder.salvage()
    data = path.read_bytes()
    assert len(data) <= 60_000 and data.endswith(MAGIC)
    got = read_complete(data)
    assert len(got) == recorder.saved > 0 and recorder.written > recorder.saved


def test_a_summary_that_does_not_fit_keeps_every_message(tmp_path):
    path = tmp_path / "run.mcap"
    clock = FakeClock()
    with FullDisk(open(path, "wb", buffering=0), capacity=10**9) as out:
        recorder = record.Recorder(out, flush_interval=1.0, clock=clock)
        _feed(recorder, clock, 25)
        recorder.flush()
        out.capacity = path.stat().st_size   # full now: the provisional end fits where it is, a summary does not
        with pytest.raises(OSError, match="No space"):
            recorder.finish()
        assert recorder.salvage()
    got = read_complete(path.read_bytes())
    assert len(got) == recorder.saved == recorder.written == 25 * 5


def test_the_plain_reader_in_time_order_reads_nothing_of_a_cut_file(tmp_path):
    """Why read_stream reads in file order: the reader's default sorts all messages first, and the cut raises."""
    path = tmp_path / "run.mcap"
    clock = FakeClock()
    with open(path, "wb", buffering=0) as out:
        _feed(record.Recorder(out, flush_interval=1.0, clock=clock), clock, 25)
    cut = path.read_bytes()[:-100]
    assert len(read_stream(cut)[0]) == 20 * 5
    for stream in (io.BytesIO(cut), io.BufferedReader(_NonSeekable(cut))):   # SeekingReader, NonSeekingReader
        got = []
        with pytest.raises(Exception):  # noqa: B017 (whatever the cut gives: here EndOfFile or a footer error)
            for message in make_reader(stream).iter_messages():
                got.append(message)
        assert got == []


def test_no_room_for_the_header_is_an_oserror_before_anything(tmp_path):
    with FullDisk(open(tmp_path / "run.mcap", "wb", buffering=0), capacity=10) as out, \
            pytest.raises(OSError, match="No space"):
        record.Recorder(out)


def _publish(sink, stop: threading.Event, period: float, sent: list[tuple[int, int]], scans: bool = True) -> None:
    """state (its step numbered) and a noisy scan every `period`; `sent` gets (step, unix ns when published).

    (The noise makes chunks as large as a real car's: identical scans compress to nothing.)
    """
    rng = np.random.default_rng(0)
    step = 0
    scan = messages()["scan"]
    while not stop.wait(period):
        step += 1
        sent.append((step, time.time_ns()))
        sink.publish("state", {**messages()["state"], "step": step})
        if scans:
            noisy = scan["distance"] + rng.normal(0.0, 0.01, len(scan["distance"]))
            sink.publish("scan", {**scan, "distance": noisy})


def test_carbot_record_on_a_full_disk_says_so_in_one_line_and_exits_1(tmp_path, monkeypatch, capsys):
    path = tmp_path / "full.mcap"
    disks: list[FullDisk] = []

    def full_disk(name):
        disks.append(FullDisk(open(name, "wb", buffering=0), capacity=150_000))   # about 2 s of this car
        return disks[-1]

    monkeypatch.setattr(record, "_open_output", full_disk)
    endpoint = free_endpoint()
    sink = open_telemetry(loopback(listen=[endpoint]), "car1", None)
    stop = threading.Event()
    publisher = threading.Thread(target=_publish, args=(sink, stop, 0.05, []))
    publisher.start()
    try:
        code = cli.main(["record", str(path), "--duration", "15", "--connect", endpoint, "--no-multicast"])
    finally:
        stop.set()
        publisher.join()
        sink.close()
    err = capsys.readouterr().err
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"carbot record: {path}: disk full after ")
    assert lines[0].endswith("messages written); the file holds what was written")
    said = int(lines[0].split(" s (")[1].split(" messages")[0])
    got = read_complete(path.read_bytes())
    assert len(got) == said > 0
    assert disks[0].closed


@pytest.mark.slow
@pytest.mark.parametrize("scans", [True, False], ids=["states and scans", "states only"])
def test_sigkill_leaves_what_was_received_until_a_second_before_readable(tmp_path, scans):
    """kill -9 after >= 10 s: of the states published from the first recorded one until kill - 2 s, >= 80 % read.

    A car's scans fill 1 MB chunks every 2 s or so; the states alone (a few kB/s) would never fill one.
    """
    path = tmp_path / "killed.mcap"
    endpoint = free_endpoint()
    sink = open_telemetry(loopback(listen=[endpoint]), "car1", None)
    stop = threading.Event()
    sent: list[tuple[int, int]] = []
    publisher = threading.Thread(target=_publish, args=(sink, stop, 0.05, sent, scans))
    publisher.start()
    proc = subprocess.Popen([sys.executable, "-m", "carbot.cli", "record", str(path), "--connect", endpoint,
                             "--no-multicast"], env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        time.sleep(11.0)
        assert proc.poll() is None, proc.stderr.read()
        killed_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        stop.set()
        publisher.join()
        sink.close()
    data = path.read_bytes()
    got, error = read_stream(data)
    if data.endswith(MAGIC):   # killed between writes (nearly always): the file is whole
        assert error is None and read_complete(data) == got
    before = killed_ns - 2_000_000_000
    steps = sorted(json.loads(m.data)["step"] for topic, m in got
                   if topic == "carbot/car1/state" and m.log_time < before)
    assert steps, f"nothing readable ({len(data)} bytes, {error})"
    published = [step for step, t in sent if steps[0] <= step and t < before]
    feed = "states and scans" if scans else "states only"
    print(f"SIGKILL after 11 s, {feed}: {len(steps)} of {len(published)} states published from the first recorded "
          f"one until kill - 2 s readable ({len(got)} messages in all, {len(data)} bytes, "
          f"{'ends whole' if error is None else 'cut: ' + error}); newest message read "
          f"{(killed_ns - max(m.log_time for _, m in got)) / 1e9:.2f} s before the kill")
    assert len(steps) >= 0.8 * len(published)
    assert steps[0] <= 10 * 20 / 2   # recording from the first ~5 s on (the child's start and zenoh's link)
