import json

import numpy as np

from carbot.cli import main
from carbot.formation import Formation, Params
from carbot.shipped import formation_path, scenario_path
from carbot.sim.points import Sensing, simulate
from carbot.sim.scenario import build, load_scenario
from carbot.sim.trials import run_trials
from carbot.trials.run import Runner


def run_cli(capsys, *args):
    code = main(list(args))
    return code, capsys.readouterr()


def test_paper_wedge_converges_single_integrator(capsys):
    code, out = run_cli(capsys, "sim", "wedge", "--json")  # a shipped scenario, by name
    summary = json.loads(out.out)
    assert code == 0 and summary["converged"]
    assert summary["shape_error"] <= 0.10
    assert max(summary["final_D"]) < Params().delta
    assert sorted(summary["assignment"]) == list(range(7))
    assert summary["min_distance"] > Params().r_d and summary["collisions"] == 0


def test_paper_t_converges_double_integrator_with_restricted_visibility():
    scenario, base = load_scenario(scenario_path("t5"))
    formation, start, sensing = build(scenario, base)
    assert scenario.dynamics == "double" and sensing.hidden_pairs
    # the imposed visibility: agent 0 sees only agent 1
    assert len(sensing.neighbours(start, 0)) == 1 and len(sensing.neighbours(start, 1)) == 4
    result = simulate(formation, scenario.params, start, scenario.dynamics, scenario.iterations, sensing)
    assert result.converged and result.shape_error <= 0.10 and result.collisions == 0


def test_double_integrator_respects_its_acceleration_limit_over_a_run():
    f = Formation.load(formation_path("square4"))
    params = Params()
    start = np.array([[0.0, 0.0], [3.0, 0.2], [2.8, 3.1], [0.3, 2.5]])
    result = simulate(f, params, start, "double", 100)
    assert np.all(np.diff(result.speeds, axis=0) <= params.accel_limit + 1e-12)


def test_plot_is_written(tmp_path, capsys):
    out = tmp_path / "wedge.png"
    code, _ = run_cli(capsys, "sim", str(scenario_path("wedge")), "--plot", str(out))  # by its path
    assert code == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_formation_is_a_clear_error(capsys):
    code, out = run_cli(capsys, "sim", "--formation", "pentagram")
    assert code == 2
    assert "pentagram: not a shipped formation (known names: diamond4, line4, square4" in out.err
    code, out = run_cli(capsys, "sim", "--formation", "mine/pentagram.yaml")
    assert code == 2
    assert "mine/pentagram.yaml: no such formation file (known names: diamond4" in out.err


def test_sensing_hides_the_given_pairs_and_far_agents():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    assert len(Sensing(hidden_pairs=((0, 1),)).neighbours(pos, 0)) == 1
    assert len(Sensing(radius=2.0).neighbours(pos, 0)) == 1
    assert len(Sensing().neighbours(pos, 0)) == 2


def test_trials_table_counts_every_trial():
    scenario, _ = load_scenario("wedge")
    rows = run_trials(scenario, 3, ["square4"], ["single"], ["joint", "greedy"], ["convolved"], Runner(workers=1))
    assert [(r["assignment"], r["trials"]) for r in rows] == [("joint", 3), ("greedy", 3)]
    for r in rows:
        assert 0.0 <= r["success_rate"] <= 1.0
        assert r["worst_min_distance"] > Params().r_d


def test_an_impossible_random_start_is_a_config_error(tmp_path, capsys):
    bad = tmp_path / "crowded.yaml"
    bad.write_text("formation: wedge7\nstart:\n  side: 1.0\n  min_spacing: 0.9\n")
    code, out = run_cli(capsys, "sim", str(bad))
    assert code == 2
    assert out.err.startswith(f"carbot sim: error: {bad}: start: cannot place 7 agents 0.9 m apart")


def test_trials_reject_a_bad_formation_before_starting(capsys):
    code, out = run_cli(capsys, "sim", "--trials", "2", "--formations", "square4,nosuch")
    assert code == 2 and "nosuch: not a shipped formation (known names: " in out.err
