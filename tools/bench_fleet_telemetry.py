"""Seven dry-run daemons publishing telemetry at full rate: what a subscriber gets, and whether the
control loops notice.

Each daemon is `carbot run --dry-run --keep-running` in continuous mode (a control cycle on every
scan, ~5.5 Hz: the most it publishes), in its own process, listening on its own endpoint. Cases:
  none         telemetry on, nobody subscribed
  subscriber   a subscriber in this process counts every message by its per-key sequence numbers
  slow         the same subscriber, sleeping 50 ms in every callback
  unreachable  each daemon connects to an endpoint where nothing listens (and listens nowhere)
Each daemon prints its control loop's median latency and period when stopped (SIGTERM).

    .venv/bin/python tools/bench_fleet_telemetry.py --cars 7 --seconds 20
"""

from __future__ import annotations

import argparse
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SUMMARY = re.compile(r"latency median ([\d.]+) ms, period median ([\d.]+) ms")


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def start(cars: int, case: str, folder: Path) -> tuple[list[subprocess.Popen], list[str]]:
    processes, endpoints = [], []
    for k in range(cars):
        endpoint = free_endpoint()
        endpoints.append(endpoint)
        where = f"connect: ['{free_endpoint()}'], listen: []" if case == "unreachable" else f"listen: ['{endpoint}']"
        config = folder / f"car{k}.yaml"
        config.write_text(f"car: car{k}\ncontroller: {{mode: continuous}}\ndrive: {{throttle: {{arm_s: 0.2}}}}\n"
                          f"dry_run: {{seed: {k}}}\ntelemetry: {{enabled: true, multicast: false, {where}}}\n")
        processes.append(subprocess.Popen([sys.executable, "-m", "carbot.cli", "run", "--dry-run", "--keep-running",
                                           "--config", str(config)], stdout=subprocess.PIPE,
                                          stderr=subprocess.DEVNULL, text=True))
    return processes, endpoints


class Counter:
    def __init__(self, slow: bool):
        self.slow = slow
        self.lock = threading.Lock()
        self.seen: dict[str, list[int]] = {}

    def __call__(self, sample) -> None:
        from carbot.telemetry.session import sequence_of

        with self.lock:
            self.seen.setdefault(str(sample.key_expr), []).append(sequence_of(sample) or 0)
        if self.slow:
            time.sleep(0.05)

    def received_share(self) -> tuple[int, int]:
        """(received, expected): expected from each key's first to last sequence number seen."""
        with self.lock:
            got = sum(len(v) for v in self.seen.values())
            expected = sum(max(v) - min(v) + 1 for v in self.seen.values())
        return got, expected


def run_case(cars: int, seconds: float, case: str) -> dict:
    from carbot.config import load
    from carbot.telemetry import TelemetryConfig
    from carbot.telemetry.session import open_session

    with tempfile.TemporaryDirectory() as folder:
        processes, endpoints = start(cars, case, Path(folder))
        session = counter = None
        if case in ("subscriber", "slow"):
            session = open_session(load(TelemetryConfig, {"enabled": True, "multicast": False, "listen": [],
                                                          "connect": endpoints}))
            counter = Counter(slow=case == "slow")
            session.declare_subscriber("carbot/**", counter)
        time.sleep(seconds)
        for p in processes:
            p.terminate()
        outputs = [p.communicate(timeout=180)[0] for p in processes]
        if session is not None:
            session.close()
    timings = [tuple(map(float, m.groups())) for m in (SUMMARY.search(o) for o in outputs) if m]
    result = {"case": case, "daemons reporting": len(timings),
              "latency median (ms)": statistics.median(t[0] for t in timings) if timings else None,
              "period median (ms)": statistics.median(t[1] for t in timings) if timings else None}
    if counter is not None:
        got, expected = counter.received_share()
        result["received"] = f"{got}/{expected} ({100.0 * got / max(expected, 1):.2f} %)"
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--cases", default="none,subscriber,slow,unreachable")
    args = parser.parse_args()
    for case in args.cases.split(","):
        print(run_case(args.cars, args.seconds, case), flush=True)


if __name__ == "__main__":
    main()
