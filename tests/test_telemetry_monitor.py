"""`carbot monitor --text`: the fleet model from keys and bytes, the table, and a live run over loopback."""

from __future__ import annotations

import argparse
import threading

from telemetry_messages import messages
from zenoh_helpers import free_endpoint, loopback

from carbot.monitor import cli
from carbot.monitor.fleet import Fleet, table
from carbot.telemetry import codec, open_telemetry


def _feed(fleet: Fleet, car: str, now: float) -> None:
    for topic, message in messages().items():
        fleet.sample(f"carbot/{car}/{topic}", codec.encode(topic, message), now)


def test_a_car_row_shows_state_target_cost_speed_health_and_age():
    fleet = Fleet()
    fleet.liveliness("carbot/car1", True)
    _feed(fleet, "car1", now=10.0)
    [row] = fleet.rows(now=12.5)
    assert row == {"car": "car1", "link": "alive", "state": "moving", "reason": "step 3 of the plan",
                   "target": "2", "D": "0.75", "speed": "0.40", "lidar": "ok", "drive": "ok", "lost": "0",
                   "age": "2.5s"}


def test_a_car_that_left_stays_listed_as_gone():
    fleet = Fleet()
    fleet.liveliness("carbot/car2", True)
    fleet.liveliness("carbot/car2", False)
    [row] = fleet.rows(now=0.0)
    assert row["link"] == "gone" and row["state"] == "-" and row["age"] == "-"


def test_the_trail_follows_the_known_poses_and_a_bad_pose_is_counted_not_kept():
    fleet = Fleet()
    pose = messages()["pose"]
    for x in (-2.5, -2.5, -2.4):  # standing still adds nothing
        fleet.sample("carbot/car1/pose", codec.encode("pose", {**pose, "x": x}), 1.0)
    fleet.sample("carbot/car1/pose", codec.encode("pose", {**pose, "known": False, "x": None, "y": None,
                                                           "heading": None}), 2.0)
    fleet.sample("carbot/car1/pose", codec.encode("pose", {**pose, "y": None}), 3.0)  # known, but where?
    car = fleet.snapshot(now=4.0)["cars"]["car1"]
    assert car["trail"] == [(-2.5, -1.0), (-2.4, -1.0)]
    assert car["latest"]["pose"]["known"] is False and car["row"]["link"] == "gone (1 bad)"


def test_undecodable_or_invalid_payloads_are_counted_and_commands_ignored():
    fleet = Fleet()
    fleet.sample("carbot/car1/scan", b"garbage", 1.0)
    fleet.sample("carbot/car1/control", b'{"v": 1, "speed": "fast"}', 1.0)  # decodes, but is no control message
    fleet.sample("carbot/car1/cmd/stop", b"", 1.0)
    fleet.sample("carbot/car3/unknown", b"{}", 1.0)
    [row] = fleet.rows(now=1.0)
    assert row["car"] == "car1" and row["link"] == "gone (2 bad)" and row["speed"] == "-"


def test_gaps_in_a_key_sequence_numbers_count_as_lost_and_a_restart_does_not():
    fleet = Fleet()
    state = codec.encode("state", messages()["state"])
    for sequence in (1, 2, 5, 6):                    # 3 and 4 lost
        fleet.sample("carbot/car1/state", state, 0.0, sequence)
    fleet.sample("carbot/car1/scan", codec.encode("scan", messages()["scan"]), 0.0, 1)  # its own sequence
    fleet.sample("carbot/car1/state", state, 0.0, 1)  # the car restarted
    fleet.sample("carbot/car1/state", state, 0.0, 2)
    fleet.sample("carbot/car1/state", state, 0.0)     # a sample without a number: not counted either way
    assert fleet.rows(now=0.0)[0]["lost"] == "2"


def test_table_has_a_header_and_one_line_per_car_sorted():
    fleet = Fleet()
    for car in ("car2", "car1"):
        fleet.liveliness(f"carbot/{car}", True)
        _feed(fleet, car, now=0.0)
    lines = table(fleet.rows(now=1.0)).splitlines()
    assert lines[0].split() == ["car", "link", "state", "reason", "target", "D", "speed", "lidar", "drive", "lost",
                                "age"]
    assert [line.split()[0] for line in lines[1:]] == ["car1", "car2"]
    assert "no cars yet" in table([])


def test_monitor_text_shows_a_live_car(capsys):
    endpoint = free_endpoint()
    sink = open_telemetry(loopback(listen=[endpoint]), "car7", None)
    stop = threading.Event()

    def drive():
        while not stop.wait(0.05):
            for topic, message in messages().items():
                sink.publish(topic, message)

    publisher = threading.Thread(target=drive)
    publisher.start()
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["monitor", "--text", "--interval", "0.5", "--duration", "1.6",
                              "--connect", endpoint, "--no-multicast"])
    try:
        assert args.run(args) == 0
    finally:
        stop.set()
        publisher.join()
        sink.close()
    last = capsys.readouterr().out.strip().split("\n\n")[-1].splitlines()
    assert last[1].split()[:3] == ["car7", "alive", "moving"]
