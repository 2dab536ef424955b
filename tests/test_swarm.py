"""carbot swarm: several daemons in one simulated room, connected only by the room."""

import json
import time

import pytest

from carbot.cli import main
from carbot.swarm.config import check_cars, write_config
from carbot.swarm.run import run_swarm
from carbot.swarm.world import swarm_scene

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

SEED = 1  # a start from which the square forms (see test_a_square_of_four_forms)


def _run(tmp_path, formation="square4", seed=SEED, max_steps=200, reverse="double_tap", mode="stepwise"):
    config = tmp_path / "car.yaml"
    loaded = write_config(config, formation, reverse, mode=mode)
    scene = swarm_scene("lab6x5", check_cars(loaded, None), seed)
    return run_swarm(scene, config, max_steps, seed)


def test_start_poses_are_seeded_inside_the_room_and_apart():
    a, b = swarm_scene("lab6x5", 4, 3), swarm_scene("lab6x5", 4, 3)
    assert [a.pose(n) for n in a.car_names] == [b.pose(n) for n in b.car_names]
    assert [a.pose(n) for n in a.car_names] != [swarm_scene("lab6x5", 4, 4).pose(n) for n in a.car_names]
    assert not a.config.boxes and not a.config.posts  # the room and the column only
    for name in a.car_names:
        x, y, _ = a.pose(name)
        assert 0.3 < x < 5.7 and 0.3 < y < 4.7


def test_a_square_of_four_forms(tmp_path):
    result, _ = _run(tmp_path)
    assert result.converged
    assert result.collisions == 0
    assert result.shape_error < 0.15


def test_a_continuous_square_forms_without_contact_and_sooner(tmp_path):
    """Continuous mode: every car plans on every scan while it moves; the run is measured in time and
    distance driven (no steps), and over three starts the square forms sooner than stepping does
    (not from every start: docs/results.md)."""
    continuous, stepwise = [], []
    for seed in (0, 1, 2):
        result, _ = _run(tmp_path, seed=seed, mode="continuous")
        assert result.converged and result.ended == "converged"
        assert result.collisions == 0 and result.fixed_contacts == 0
        assert result.mode == "continuous" and result.distance > 0.5
        continuous.append(result.time_to_form)
        stepped, _ = _run(tmp_path, seed=seed)
        assert stepped.converged
        stepwise.append(stepped.time_to_form)
    assert sum(continuous) < sum(stepwise)


def test_no_car_bodies_touch_and_the_run_is_measured(tmp_path):
    result, trajectories = _run(tmp_path, max_steps=20)
    assert result.collisions == 0 and result.fixed_contacts == 0
    assert result.min_body_distance > 0.0
    assert 1 <= result.steps <= 20 + 1  # the last steps may end at once in several cars
    assert set(trajectories) == {"c0", "c1", "c2", "c3"}
    assert any(len({(x, y) for _, x, y, _ in track}) > 1 for track in trajectories.values())  # cars moved


def test_the_same_seed_gives_the_same_run(tmp_path):
    first, _ = _run(tmp_path, max_steps=10)
    second, _ = _run(tmp_path, max_steps=10)
    assert first == second
    third, _ = _run(tmp_path, seed=SEED + 1, max_steps=10)
    assert third != first


def test_json_output_has_every_field(capsys):
    code = main(["swarm", "--formation", "square4", "--seed", "2", "--max-steps", "5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["converged"] else 1)
    assert set(out) == {"formation", "cars", "seed", "converged", "ended", "steps", "sim_time", "min_body_distance",
                        "collisions", "fixed_contacts", "shape_error", "in_place", "mode", "distance",
                        "people_contacts", "time_to_form"}
    assert out["mode"] == "stepwise" and out["distance"] > 0
    assert out["formation"] == "square4" and out["cars"] == 4 and out["seed"] == 2
    assert out["sim_time"] > 0


def test_plot_is_written(tmp_path):
    picture = tmp_path / "swarm.png"
    main(["swarm", "--seed", "2", "--max-steps", "3", "--plot", str(picture)])
    assert picture.read_bytes()[:4] == b"\x89PNG"


def test_the_picture_shows_the_furniture_and_the_doors(tmp_path):
    # The same run drawn in the empty room and with a box, a bin, a person and an open door: the
    # furnished picture differs, and only there (the cars' tracks are the same).
    from carbot.formation import Formation
    from carbot.swarm.plot import plot_swarm
    from carbot.swarm.run import SwarmResult
    from carbot.world import Scene

    cars = [{"name": "c0", "pose": [1.0, 1.0, 0.0]}]
    empty = {"room": {"size": [6.0, 5.0]}, "cars": cars}
    furnished = {**empty, "boxes": [{"centre": [3.0, 4.6], "size": [1.2, 0.4]}],
                 "posts": [{"centre": [0.5, 4.5], "radius": 0.15}],
                 "people": [{"path": [[2.0, 2.0], [4.0, 2.0]], "speed": 0.5}],
                 "doors": [{"wall": "west", "at": 2.5, "width": 0.9}]}
    tracks = {"c0": [(0.0, 1.0, 1.0, 0.0), (1.0, 1.5, 1.2, 0.3)]}
    result = SwarmResult("square4", 1, 0, False, "max_steps", 1, 1.0, 9.0, 0, 0, 1.0, 0)
    pictures = []
    for name, scene in (("empty", empty), ("furnished", furnished), ("again", empty)):
        path = tmp_path / f"{name}.png"
        plot_swarm(Scene.from_dict(scene), tracks, Formation([[0.0, 0.0], [1.0, 0.0]], "pair"), result, path)
        pictures.append(path.read_bytes())
    assert pictures[0] == pictures[2] and pictures[1] != pictures[0]


@pytest.mark.parametrize("argv, message", [
    (["--formation", "nope"], "'nope': not a shipped formation (known names: diamond4, line4"),
    (["--formation", "square4", "--cars", "5"], "square4' has 4 places"),
    (["--formation", "wedge7", "--cars", "3"], "wedge7' has 7 places"),
    (["--max-steps", "0"], "--max-steps"),
    (["--trials", "0"], "--trials"),
    (["--trials", "1", "--reverse-list", "sideways"], "reverse modes"),
    (["--trials", "1", "--modes", "stepwise,fast"], "--modes: expected a comma-separated list of stepwise"),
])
def test_bad_requests_are_one_clear_line(capsys, argv, message):
    assert main(["swarm", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_trials_print_a_table_and_stream_each_trial(capsys, tmp_path):
    out = tmp_path / "swarm.jsonl"
    assert main(["swarm", "--trials", "1", "--formations", "square4", "--reverse-list", "disabled",
                 "--modes", "stepwise,continuous", "--max-steps", "3", "--jobs", "1", "--json",
                 "--json-out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["mode"] for row in rows] == ["stepwise", "continuous"]
    for row in rows:
        assert row["formation"] == "square4" and row["cars"] == 4 and row["reverse"] == "disabled"
        assert row["trials"] == 1 and 0.0 <= row["success_rate"] <= 1.0
    header, *records = map(json.loads, out.read_text().splitlines())
    assert header == {"table": "carbot swarm", "settings": {"max_steps": 3}}
    assert [{k: v for k, v in record.items() if k != "result"} for record in records] == [
        {"formation": "square4", "seed": 0, "reverse": "disabled", "mode": mode, "furniture": "none"}
        for mode in ("stepwise", "continuous")]
    assert all(record["result"]["cars"] == 4 for record in records)
    assert records[0]["result"]["steps"] <= 4


def test_trials_have_a_furniture_column(capsys):
    assert main(["swarm", "--trials", "1", "--formations", "square4", "--reverse-list", "disabled",
                 "--furniture", "none,random", "--max-steps", "2", "--jobs", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["furniture"] for row in rows] == ["none", "random"]
    assert all(row["trials_with_contact"] >= row["trials_with_collision"] for row in rows)


def test_a_furnished_room_is_driven_in_without_touching_anything(tmp_path):
    config = tmp_path / "car.yaml"
    loaded = write_config(config, "square4")
    scene = swarm_scene("lab6x5", check_cars(loaded, None), 2, "random")
    assert scene.config.boxes  # furniture there
    result, _ = run_swarm(scene, config, 30, 2)
    assert result.collisions == 0 and result.fixed_contacts == 0 and result.people_contacts == 0


def test_four_daemons_in_their_own_processes_form_the_square(capsys):
    """--hil: each daemon its own process, telemetry off, its own fake lidar and pigpiod: they share
    nothing but the room, and still converge."""
    started = time.monotonic()
    code = main(["swarm", "--formation", "square4", "--seed", str(SEED), "--hil", "--timeout", "150", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["converged"], out
    assert code == 0
    assert out["collisions"] == 0
    assert time.monotonic() - started < 200


def test_a_hil_car_in_its_place_counts_as_in_place_between_its_plans():
    from carbot.swarm.hil import _last_state

    log = ("12:00:00.000 I carbot.daemon: state moving (towards its goal 0.40 m away)\n"
           "12:00:01.000 I carbot.daemon: state converged (D < 0.05)\n"
           "12:00:01.100 I carbot.daemon: state scanning\n"
           "12:00:01.300 I carbot.daemon: state planning\n")
    assert _last_state(log) == "converged"
    assert _last_state(log + "12:00:01.310 I carbot.daemon: state holding (heading lost: no_column)\n") == "holding"
