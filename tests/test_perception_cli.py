"""`carbot perceive`: scan files in, one JSON line per scan out; user mistakes are one line, exit 2."""

import json
import math

import numpy as np

from carbot.cli import main
from carbot.world import A1M8, ground_truth, load_scene


def lab():
    """The lab with car a 1.3 m from the column: one scan tells north there (tests/test_perception.py)."""
    scene = load_scene("lab6x5")
    scene.set_pose("a", (4.5, 3.6, 0.0))
    return scene


def scan_line(scene, car="a", seed=0):
    raw = A1M8().revolution(scene, car, np.random.default_rng(seed))
    points = [[int(q), float(a), float(d)] for q, a, d in zip(raw.quality, raw.angle_deg, raw.distance_mm)]
    return json.dumps({"t": 1700000000.0 + seed, "points": points})


def test_every_scan_gives_one_json_line(tmp_path, capsys):
    scene = lab()
    path = tmp_path / "scans.jsonl"
    path.write_text("\n".join([scan_line(scene, seed=0), "", scan_line(scene, seed=1),
                               json.dumps({"t": 0.0, "points": []})]) + "\n")
    assert main(["perceive", str(path)]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["status"] for line in lines] == ["ok", "ok", "too_few_points"]
    truth = ground_truth(scene, "a")
    for line in lines[:2]:
        assert set(line) == {"status", "heading_deg", "column", "neighbours"}
        assert abs(line["heading_deg"] - math.degrees(truth.heading)) < 1.0
        assert abs(line["column"]["x"] - truth.column[0]) < 0.05 and abs(line["column"]["y"] - truth.column[1]) < 0.05
        found = np.array([[n["x"], n["y"]] for n in line["neighbours"]])
        for where in truth.neighbours.values():
            assert np.hypot(*(found - where).T).min() < 0.1
    assert lines[2] == {"status": "too_few_points", "heading_deg": None, "column": None, "neighbours": []}


def test_a_malformed_line_names_its_number(tmp_path, capsys):
    path = tmp_path / "scans.jsonl"
    path.write_text(scan_line(load_scene("lab6x5")) + "\n{not json\n")
    assert main(["perceive", str(path)]) == 2
    captured = capsys.readouterr()
    assert len(captured.out.splitlines()) == 1  # the good scan before it was printed
    assert "line 2" in captured.err and "Traceback" not in captured.err
    assert len(captured.err.strip().splitlines()) == 1


def test_points_that_are_not_triples_of_numbers_are_named(tmp_path, capsys):
    path = tmp_path / "scans.jsonl"
    path.write_text(json.dumps({"t": 0, "points": [[15, 10.0, 1000.0], [15, "x", 1000.0]]}) + "\n")
    assert main(["perceive", str(path)]) == 2
    assert "line 1: points[1]" in capsys.readouterr().err


def test_a_missing_file_and_a_bad_config_are_one_line_errors(tmp_path, capsys):
    assert main(["perceive", str(tmp_path / "nope.jsonl")]) == 2
    assert "cannot read" in capsys.readouterr().err
    scans = tmp_path / "scans.jsonl"
    scans.write_text("")
    config = tmp_path / "perception.yaml"
    config.write_text("car_length: -1\n")
    assert main(["perceive", str(scans), "--config", str(config)]) == 2
    assert "car_length" in capsys.readouterr().err


def test_a_config_file_sets_the_mounting_yaw(tmp_path, capsys):
    scene = lab()
    scans = tmp_path / "scans.jsonl"
    scans.write_text(scan_line(scene) + "\n")
    config = tmp_path / "perception.yaml"
    config.write_text(f"sensor: {{mount_yaw: {math.pi / 2}}}\n")  # the lidar said to be turned: the heading too
    assert main(["perceive", str(scans), "--config", str(config)]) == 0
    line = json.loads(capsys.readouterr().out)
    assert line["status"] == "ok" and abs(line["heading_deg"] + 90.0) < 1.0
