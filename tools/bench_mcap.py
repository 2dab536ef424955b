"""Which MCAP writer for `carbot record`: the `mcap` package's Writer (carbot.telemetry.record) or foxglove-sdk's.

    PYTHONPATH=. .venv/bin/python tools/bench_mcap.py [--cars 4] [--seconds 30]

The same stream for both: --cars cars, each a revolution every 1/6.4 s (400
returns), a perception, pose and view every 1.5 s, state changes and health
at 1 Hz; decoded, checked and drawn (carbot.telemetry.foxglove_scene) alike.
"mcap" writes it through carbot's Recorder (carbot channels JSON, Foxglove's
protobuf, 1 s chunks with a provisional end); "sdk" logs the same messages on
foxglove-sdk channels into foxglove.open_mcap (its defaults: 1 MiB zstd
chunks). Prints, for each: the file's size, CPU per message (process time
over every message handed in, drawing included), and what a SIGKILL leaves:
a child writes in real time for --kill-after seconds and kills itself; the
plain `mcap` reader then reads the file as a stream.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from carbot.telemetry import codec

RATE_HZ = 6.4


def stream(cars: int, seconds: float):
    """(key, payload, time_ns) in time order, as `carbot record` receives them."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from telemetry_messages import messages

    rng = np.random.default_rng(0)
    base = messages(n=400, bins=360)
    out = []
    t0 = time.time_ns()
    for k in range(int(seconds * RATE_HZ)):
        t = t0 + int(k / RATE_HZ * 1e9)
        for c in range(cars):
            car = f"car{c + 1}"
            distance = rng.uniform(0.2, 6.0, 400)
            distance[rng.random(400) < 0.4] = 0.0  # no-returns, as real units give
            scan = codec.encode("scan", {**base["scan"], "seq": k, "distance": distance})
            out.append((f"carbot/{car}/scan", scan, t))
            if k % 10 == c % 10:
                for topic in ("perception", "pose", "view"):
                    out.append((f"carbot/{car}/{topic}", codec.encode(topic, base[topic]), t))
            if k % 6 == 0:
                state = "moving" if (k // 6 + c) % 2 else "holding"
                out.append((f"carbot/{car}/state", codec.encode("state", {**base["state"], "state": state}), t))
                out.append((f"carbot/{car}/health", codec.encode("health", base["health"]), t))
    return out


class SdkRecorder:
    """The same messages into foxglove-sdk's MCAP writer, on its own channels."""

    def __init__(self, path: str):
        import foxglove

        from carbot.telemetry.foxglove_scene import SwarmScene

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._context)
        self._scene = SwarmScene()
        self._channels: dict = {}

    def _channel(self, topic, factory):
        if topic not in self._channels:
            self._channels[topic] = factory()
        return self._channels[topic]

    def add(self, key, payload, time_ns):
        from foxglove import channels

        from carbot.telemetry.schemas import SCHEMAS
        from carbot.telemetry.valid import valid

        _, car, topic = key.split("/")
        message = valid(topic, payload)
        schema = self._foxglove.Schema(name=f"carbot.{topic}", encoding="jsonschema",
                                       data=json.dumps(SCHEMAS[topic]).encode())
        self._channel(key, lambda: self._foxglove.Channel(key, schema=schema, message_encoding="json",
                                                          context=self._context)).log(
            json.dumps(message, separators=(",", ":")).encode(), log_time=time_ns)
        for channel, drawn in self._scene.update(car, topic, message, time_ns):
            typed = getattr(channels, f"{type(drawn).__name__}Channel")
            self._channel(channel, lambda t=typed, c=channel: t(c, context=self._context)).log(drawn, log_time=time_ns)

    def tick(self):
        pass

    def finish(self):
        self._writer.close()


def _recorder(kind: str, path: str):
    if kind == "sdk":
        return SdkRecorder(path), None
    from carbot.telemetry.record import Recorder

    out = open(path, "wb", buffering=0)  # noqa: SIM115 (closed by the caller)
    return Recorder(out), out


def readable(path: str) -> tuple[int, str]:
    """Messages the plain reader gets from the file read as a stream, and how the reading ended."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    count = 0
    try:
        with open(path, "rb") as f:
            for record in StreamReader(f, skip_magic=False).records:
                count += isinstance(record, Message)
    except Exception as exc:  # noqa: BLE001 (a cut file: EndOfFile, a struct or zstd error)
        return count, f"stopped at the cut ({type(exc).__name__})"
    return count, "read to its end"


def indexed(path: str) -> str:
    """What the plain reader's default (seeking, summary first) makes of the file."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return f"{sum(1 for _ in make_reader(f).iter_messages())} by the default reader"
    except Exception as exc:  # noqa: BLE001
        return f"the default reader fails ({type(exc).__name__})"


def child(kind: str, path: str, cars: int, kill_after: float) -> None:
    recorder, _ = _recorder(kind, path)
    started = time.monotonic()
    given = 0
    for key, payload, t in stream(cars, kill_after + 5):
        recorder.add(key, payload, t)
        given += 1
        recorder.tick()
        if given % (cars * 3) == 0:
            time.sleep(1 / RATE_HZ)  # about real time: a revolution per car per 1/6.4 s
        if time.monotonic() - started >= kill_after:
            print(given, flush=True)
            os.kill(os.getpid(), signal.SIGKILL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--kill-after", type=float, default=5.0)
    parser.add_argument("--child", choices=["mcap", "sdk"], help=argparse.SUPPRESS)
    parser.add_argument("--path", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.path, args.cars, args.kill_after)
        return
    messages = stream(args.cars, args.seconds)
    with tempfile.TemporaryDirectory() as folder:
        for kind in ("mcap", "sdk"):
            path = f"{folder}/{kind}.mcap"
            recorder, out = _recorder(kind, path)
            cpu = time.process_time()
            for key, payload, t in messages:
                recorder.add(key, payload, t)
                recorder.tick()
            recorder.finish()
            cpu = time.process_time() - cpu
            if out:
                out.close()
            size = os.path.getsize(path)
            got, _ = readable(path)
            killed = f"{folder}/{kind}-killed.mcap"
            done = subprocess.run([sys.executable, __file__, "--child", kind, "--path", killed, "--cars",
                                   str(args.cars), "--kill-after", str(args.kill_after)],
                                  capture_output=True, text=True)
            given = int(done.stdout.strip() or 0)
            left, how = readable(killed)
            print(f"{kind:4}: {len(messages)} telemetry messages -> {got} MCAP messages, {size / 1e6:.2f} MB "
                  f"({size / args.seconds / 1e3:.0f} kB/s for {args.cars} cars), "
                  f"{cpu / len(messages) * 1e6:.0f} us CPU per telemetry message; "
                  f"SIGKILL after {args.kill_after:g} s ({given} handed in): {left} MCAP messages readable as a "
                  f"stream, {how}; {indexed(killed)}")


if __name__ == "__main__":
    main()
