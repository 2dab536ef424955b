"""The monitor's page in headless Chromium, against four dry-run cars: the map shows each where the
simulation has it, and a card its scan and view. The screenshot is kept in out/ (CARBOT_ARTIFACTS to put
it elsewhere)."""

import json
import math
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from zenoh_helpers import free_endpoint, wait_until

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(os.environ.get("CARBOT_ARTIFACTS", Path(__file__).resolve().parents[1] / "out"))
# What the machine's closed network needs (no background connections, no sandbox as root).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (.ci/run installs it)")]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fleet(port: int) -> dict:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/fleet", timeout=1) as reply:
            return json.load(reply)
    except OSError:
        return {}


# Four cars standing in the shipped square4's corners (1.5 m side), the column in the NE corner at
# (5.5, 4.5): converged from the start, so each stands where the scene puts it.
SCENE = """room: {size: [6.0, 5.0]}
column: {size: 0.30, from_north: 0.50, from_east: 0.50}
cars:
  - {name: a, pose: [3.00, 3.00, 0.30]}
  - {name: b, pose: [1.50, 1.50, 0.00]}
  - {name: c, pose: [3.00, 1.50, 1.57]}
  - {name: d, pose: [1.50, 3.00, 0.40]}
"""
COLUMN = (5.5, 4.5)


def _car(tmp_path, name: str, letter: str, endpoint: str, scene: Path) -> subprocess.Popen:
    config = tmp_path / f"{name}.yaml"
    config.write_text(f"car: {name}\ndrive: {{throttle: {{arm_s: 0.2}}}}\n"
                      f"dry_run: {{car: {letter}, scene: '{scene}'}}\n"
                      f"telemetry: {{enabled: true, multicast: false, listen: ['{endpoint}']}}\n")
    return subprocess.Popen([sys.executable, "-m", "carbot.cli", "run", "--dry-run", "--keep-running",
                             "--config", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _placed(port: int) -> dict:
    """car -> its pose message, for the cars the monitor has a known pose of."""
    cars = _fleet(port).get("cars", {})
    return {name: car["latest"]["pose"] for name, car in cars.items()
            if car.get("latest", {}).get("pose", {}).get("known")}


def test_the_map_shows_four_dry_run_cars_where_they_stand_and_a_card_with_scan_and_view(tmp_path):
    scene = tmp_path / "square.yaml"
    scene.write_text(SCENE)
    letters = {"car1": "a", "car2": "b", "car3": "c", "car4": "d"}
    endpoints = {name: free_endpoint() for name in letters}
    port = _free_port()
    processes = [_car(tmp_path, name, letters[name], endpoints[name], scene) for name in letters]
    connect = [arg for e in endpoints.values() for arg in ("--connect", e)]
    processes.append(subprocess.Popen([sys.executable, "-m", "carbot.cli", "monitor", "--port", str(port), *connect,
                                       "--no-multicast"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        # Every car is up with a pose and a scan at the monitor; then the page shows them within 5 s.
        assert wait_until(lambda: len(_placed(port)) == 4 and all(
            "scan" in car["latest"] for car in _fleet(port)["cars"].values()), timeout=60)
        started = time.monotonic()
        profile = tmp_path / "chromium"
        dom = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=5000",
                              "--dump-dom", f"http://127.0.0.1:{port}/"],
                             capture_output=True, text=True, timeout=60).stdout
        assert time.monotonic() - started < 30
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=5000",
                        "--window-size=1400,900", f"--screenshot={ARTIFACTS / 'monitor.png'}",
                        f"http://127.0.0.1:{port}/"], capture_output=True, timeout=60)
    finally:
        for process in processes:
            process.terminate()
            process.wait(timeout=10)
    positions = _positions(dom)
    assert set(positions) == set(letters)
    for name, letter in letters.items():
        x, y = next(pose[:2] for car in SCENE.splitlines() if f"name: {letter}," in car
                    for pose in [[float(v) for v in car.split("[")[1].split("]")[0].split(",")]])
        truth = (x - COLUMN[0], y - COLUMN[1])  # the room frame: origin the column's centre
        assert math.dist(positions[name], truth) < 0.10, (name, positions[name], truth)
    points = [int(v) for v in _attributes(dom, "data-points")]
    bins = [int(v) for v in _attributes(dom, "data-bins")]
    assert points and max(points) > 100  # a scan of a 6 x 5 m room: hundreds of returns
    assert bins and max(bins) == 360     # psi and psi_obj on the default 360 bins
    assert (ARTIFACTS / "monitor.png").stat().st_size > 0


def _positions(html: str) -> dict[str, tuple[float, float]]:
    """The page's own record of what its map drew: car -> (x, y), room frame."""
    found = {}
    for item in html.split("<li ")[1:]:
        attrs = dict(part.split('="', 1) for part in item.split(">")[0].replace('" ', '"\x00').split("\x00")
                     if '="' in part)
        attrs = {k.strip(): v.rstrip('"') for k, v in attrs.items()}
        if "data-x" in attrs:
            found[attrs["data-car"]] = (float(attrs["data-x"]), float(attrs["data-y"]))
    return found


def _attributes(html: str, name: str) -> list[str]:
    found, start = [], 0
    while (i := html.find(f'{name}="', start)) >= 0:
        j = html.index('"', i + len(name) + 2)
        found.append(html[i + len(name) + 2:j])
        start = j
    return found
