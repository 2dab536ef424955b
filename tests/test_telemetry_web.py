"""The browser monitor's server: page, fleet JSON, and e-stop from the page through zenoh to the car."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import pytest
from telemetry_messages import messages
from zenoh_helpers import free_endpoint, loopback, wait_until

from carbot.monitor.fleet import Fleet
from carbot.monitor.web import serve
from carbot.telemetry import Command, codec, open_telemetry

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O


@pytest.fixture
def server_for():
    servers = []

    def start(fleet, commander):
        server = serve(fleet, 0, commander)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}"

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


def _get(url: str):
    with urllib.request.urlopen(url, timeout=5) as reply:
        return reply.status, reply.headers["Content-Type"], reply.read()


def _post(url: str, headers: dict | None = None) -> int:
    request = urllib.request.Request(url, method="POST", data=b"", headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=5) as reply:
            return reply.status
    except urllib.error.HTTPError as exc:
        return exc.code


def _fleet() -> Fleet:
    fleet = Fleet()
    fleet.liveliness("carbot/car1", True)
    for topic, message in messages().items():
        fleet.sample(f"carbot/car1/{topic}", codec.encode(topic, message), time.monotonic())
    return fleet


def test_page_and_fleet_json(server_for):
    base = server_for(_fleet(), None)
    status, kind, page = _get(base + "/")
    assert status == 200 and kind.startswith("text/html") and b"carbot monitor" in page and b"/api/fleet" in page
    status, kind, body = _get(base + "/api/fleet")
    fleet = json.loads(body)
    car = fleet["cars"]["car1"]
    assert fleet["commands"] is False and car["row"]["state"] == "moving"
    assert len(car["latest"]["scan"]["angle"]) == 360 and len(car["latest"]["view"]["psi"]) == 90
    assert car["cost"][0][1] == 0.75 and car["speed"][0][1] == 0.4


def test_non_finite_values_reach_the_page_as_null(server_for):
    fleet = _fleet()
    view = {**messages()["view"], "costs": [float("inf"), 1.0]}
    fleet.sample("carbot/car1/view", codec.encode("view", view), time.monotonic())
    _, _, body = _get(server_for(fleet, None) + "/api/fleet")
    assert json.loads(body)["cars"]["car1"]["latest"]["view"]["costs"] == [None, 1.0]


def test_commands_need_them_enabled_and_the_header(server_for):
    sent = []
    on, off = server_for(_fleet(), lambda car, kind: sent.append((car, kind))), server_for(_fleet(), None)
    assert _post(off + "/api/cmd/car1/stop", {"X-Carbot": "1"}) == 403
    assert _post(on + "/api/cmd/car1/stop") == 403                       # a cross-site form post cannot add it
    assert _post(on + "/api/cmd/car1/launch", {"X-Carbot": "1"}) == 404
    assert _post(on + "/api/cmd/car1/stop", {"X-Carbot": "1"}) == 200
    assert _post(on + "/api/cmd/*/stop", {"X-Carbot": "1"}) == 200
    assert _post(on + "/api/cmd/car1/resume", {"X-Carbot": "1"}) == 200
    assert sent == [("car1", "stop"), ("*", "stop"), ("car1", "resume")]


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the page's script")
def test_the_page_script_draws_every_car_under_node(server_for, root):
    """No browser here: the page's own script, under node with a minimal DOM (tests/monitor_page_harness.js)."""
    fleet = _fleet()
    fleet.liveliness("carbot/car2", True)  # a car with nothing received yet must not break the page
    base = server_for(fleet, lambda car, kind: None)
    run = subprocess.run(["node", str(root / "tests/monitor_page_harness.js"),
                          str(root / "carbot/monitor/static/index.html"), base],
                         capture_output=True, text=True, timeout=30, check=True)
    cards = {card["car"]: card for card in map(json.loads, run.stdout.splitlines())}
    assert cards["car1"]["points"] == 360 and cards["car1"]["bins"] == 90 and cards["car1"]["status"] == ""
    assert all(n > 0 for n in cards["car1"]["drawn"].values())
    assert cards["car1"]["buttons"] == ["E-STOP", "resume"] and cards["car1"]["rows"] == 2
    assert cards["car2"]["points"] == 0 and "target -" in cards["car2"]["info"]
    # one map for all, one card shown (the first car's until another is clicked), the pose as the page has it
    assert cards["car1"]["map"] > 0 and cards["car1"]["shown"] and not cards["car2"]["shown"]
    assert (cards["car1"]["position"]["data-x"], cards["car1"]["position"]["data-y"]) == (-2.5, -1.0)
    assert "data-x" not in cards["car2"]["position"]


def test_live_page_shows_the_car_and_its_e_stop_reaches_it(tmp_path, root):
    """The monitor in another process; the car here. Data within 5 s; the page's e-stop arrives as a Command."""
    dictionary = tmp_path / "peers.txt"
    dictionary.write_text("car1:pw\nlaptop:pw\n")
    auth = {"password": "pw", "dictionary_file": str(dictionary)}
    endpoint, port = free_endpoint(), int(free_endpoint().rsplit(":", 1)[1])
    received = []
    sink = open_telemetry(loopback(listen=[endpoint], auth={"user": "car1", **auth}, commands={"enabled": True}),
                          "car1", received.append)
    config = tmp_path / "laptop.yaml"
    config.write_text(json.dumps({"listen": [], "multicast": False, "connect": [endpoint],
                                  "auth": {"user": "laptop", **auth}, "commands": {"enabled": True}}))
    code = ("import argparse\nfrom carbot.monitor import cli\np = argparse.ArgumentParser()\n"
            "cli.register(p.add_subparsers())\n"
            f"a = p.parse_args(['monitor', '--port', '{port}', '--duration', '20', '--config', {str(config)!r}])\n"
            "a.run(a)\n")
    monitor = subprocess.Popen([sys.executable, "-c", code], cwd=root, stdout=subprocess.PIPE, text=True)
    stop = threading.Event()

    def drive():
        while not stop.wait(0.1):
            for topic, message in messages().items():
                sink.publish(topic, message)

    publisher = threading.Thread(target=drive)
    publisher.start()
    try:
        assert "http://127.0.0.1:" in monitor.stdout.readline()
        t0 = time.monotonic()

        def shown() -> bool:
            car = json.loads(_get(f"http://127.0.0.1:{port}/api/fleet")[2])["cars"].get("car1")
            return bool(car and car["latest"].get("scan", {}).get("angle") and car["latest"].get("view"))

        assert wait_until(shown, timeout=5.0)
        print(f"car shown {time.monotonic() - t0:.2f} s after the page was up")
        assert _post(f"http://127.0.0.1:{port}/api/cmd/*/stop", {"X-Carbot": "1"}) == 200
        assert wait_until(lambda: Command("stop") in received, timeout=3.0)
    finally:
        stop.set()
        publisher.join()
        monitor.terminate()
        monitor.wait(10)
        sink.close()
