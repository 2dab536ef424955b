"""What publishing every lidar revolution costs the car: the loop's share and the sender's, per revolution.

    PYTHONPATH=. .venv/bin/python tools/bench_scan_publish.py [--revolutions 2000] [--returns 400]

Loop: the lidar listener the controller registers (scan_message + the
outbox's put), which runs on the asyncio loop with every revolution: what
the control loop pays. Sender: what the telemetry thread then spends on it,
encoding the binary scan and putting it on zenoh with a subscriber connected
(another session in this process, over loopback TCP), as on a car with a
laptop watching. Prints median and 99th percentile, in microseconds.

The control-cycle latency with telemetry off and on is tools/bench_daemon.py's
(`--telemetry null|zenoh`); this is the part of it that every revolution adds.
"""

from __future__ import annotations

import argparse
import socket
import statistics
import time

import numpy as np

from carbot.config import load
from carbot.sensors import Scan
from carbot.telemetry import TelemetryConfig, codec, open_telemetry
from carbot.telemetry.messages import scan_message
from carbot.telemetry.session import open_session


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _scan(seq: int, n: int, rng: np.random.Generator) -> Scan:
    angle = np.sort(rng.uniform(-np.pi, np.pi, n))[::-1]
    return Scan(seq=seq, start=seq * 0.156, end=seq * 0.156 + 0.155, angle=angle,
                distance=rng.uniform(0.2, 6.0, n), quality=rng.integers(0, 60, n), raw=[], samples=n)


def _us(samples: list[float]) -> str:
    ordered = sorted(samples)
    p99 = ordered[int(0.99 * (len(ordered) - 1))]
    return f"median {statistics.median(ordered) * 1e6:7.1f} us, p99 {p99 * 1e6:7.1f} us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revolutions", type=int, default=2000)
    parser.add_argument("--returns", type=int, default=400, help="valid returns per revolution (an A1M8: 200-400)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    scans = [_scan(i + 1, args.returns, rng) for i in range(args.revolutions)]
    endpoint = _endpoint()
    car = load(TelemetryConfig, {"enabled": True, "multicast": False, "listen": [endpoint]})
    laptop = load(TelemetryConfig, {"enabled": True, "multicast": False, "listen": [], "connect": [endpoint]})

    # the loop's share: the listener, as the controller registers it, into the real zenoh sink
    sink = open_telemetry(car, "bench", None)
    watcher = open_session(laptop)
    received = []
    watcher.declare_subscriber("carbot/bench/scan", lambda s: received.append(1))
    time.sleep(1.0)  # the link up before timing
    loop = []
    for scan in scans:
        started = time.perf_counter()
        sink.publish("scan", scan_message(scan))
        loop.append(time.perf_counter() - started)
        time.sleep(0.001)  # the sender drains between revolutions, as at 6.4 Hz it always does
    time.sleep(0.5)
    dropped = sink.dropped
    sink.close()

    # the sender's share: encode and put, timed by themselves on a publisher of the same key
    session = open_session(car)
    import zenoh
    publisher = session.declare_publisher("carbot/bench/scan", encoding=zenoh.Encoding(codec.encoding("scan")),
                                          congestion_control=zenoh.CongestionControl.DROP)
    time.sleep(1.0)
    encode, put = [], []
    for scan in scans:
        message = scan_message(scan)
        t0 = time.perf_counter()
        payload = codec.encode("scan", message)
        t1 = time.perf_counter()
        publisher.put(payload, attachment=codec.sequence(scan.seq))
        t2 = time.perf_counter()
        encode.append(t1 - t0)
        put.append(t2 - t1)
    time.sleep(0.5)
    session.close()
    watcher.close()
    print(f"{args.revolutions} revolutions of {args.returns} returns ({len(payload)} bytes each)")
    print(f"loop, listener (scan_message + outbox put): {_us(loop)}")
    print(f"sender, encode:                            {_us(encode)}")
    print(f"sender, zenoh put:                         {_us(put)}")
    print(f"sender, encode + put:                      {_us([a + b for a, b in zip(encode, put)])}")
    print(f"received by the watcher: {len(received)} of {2 * args.revolutions}; the sink dropped {dropped}")


if __name__ == "__main__":
    main()
