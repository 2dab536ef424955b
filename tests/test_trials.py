"""Monte Carlo tables (carbot.trials): jobs and their keys, the results file, resuming, progress, the options.

The tables here are of the cheapest simulation there is: point agents, few iterations, in this
process (--jobs 1) unless a test is about the pool or the cluster.
"""

from __future__ import annotations

import io
import json
import sys

import pytest

import carbot.sim.trials
from carbot.cli import main
from carbot.errors import UserError
from carbot.trials.job import Job, by_cell, grid
from carbot.trials.progress import Progress
from carbot.trials.results import ResultsFile

TABLE = ["sim", "--trials", "2", "--formations", "square4,line4", "--dynamics-list", "single",
         "--assignments", "joint,greedy", "--iterations", "40", "--json", "--progress", "off"]


def table(capsys, *argv: str) -> tuple[int, list[dict]]:
    code = main([*TABLE, *argv])
    out = capsys.readouterr().out
    return code, (json.loads(out) if code == 0 else [])


def records(path) -> list[dict]:
    lines = path.read_text().splitlines()
    assert json.loads(lines[0])["table"] == "carbot sim"
    return [json.loads(line) for line in lines[1:]]


def test_a_job_is_its_formation_seed_and_options_whatever_their_order():
    a = Job.make("t5", 3, {"reverse": "disabled", "mode": "continuous"})
    assert a == Job.make("t5", 3, {"mode": "continuous", "reverse": "disabled"})
    assert a.key() == {"formation": "t5", "seed": 3, "mode": "continuous", "reverse": "disabled"}
    assert Job.from_key(a.key()) == a and a.option("mode") == "continuous"
    assert a.cell == {"formation": "t5", "mode": "continuous", "reverse": "disabled"}
    with pytest.raises(ValueError, match="seed"):
        Job.make("t5", 3, {"seed": 4})


def test_the_grid_is_formations_then_options_as_listed_then_seeds():
    jobs = grid(["a", "b"], range(2), {"reverse": ["x", "y"], "mode": ["m"]})
    assert [(j.formation, j.option("reverse"), j.seed) for j in jobs] == [
        ("a", "x", 0), ("a", "x", 1), ("a", "y", 0), ("a", "y", 1),
        ("b", "x", 0), ("b", "x", 1), ("b", "y", 0), ("b", "y", 1)]
    rows = by_cell(jobs, [{"n": i} for i in range(len(jobs))])
    assert [(cell["formation"], cell["reverse"], [r["n"] for r in results]) for cell, results in rows] == [
        ("a", "x", [0, 1]), ("a", "y", [2, 3]), ("b", "x", [4, 5]), ("b", "y", [6, 7])]


def test_the_same_table_from_one_process_and_from_a_pool(capsys):
    code, alone = table(capsys, "--jobs", "1")
    assert code == 0 and [(r["formation"], r["assignment"], r["trials"]) for r in alone] == [
        ("square4", "joint", 2), ("square4", "greedy", 2), ("line4", "joint", 2), ("line4", "greedy", 2)]
    assert table(capsys, "--jobs", "2") == (0, alone)


def test_json_out_streams_one_record_per_trial_with_its_key(tmp_path, capsys):
    out = tmp_path / "trials.jsonl"
    code, rows = table(capsys, "--jobs", "1", "--json-out", str(out))
    assert code == 0
    header = json.loads(out.read_text().splitlines()[0])
    assert header["settings"]["iterations"] == 40 and "formation" not in header["settings"]
    found = records(out)
    assert sorted((r["formation"], r["assignment"], r["seed"]) for r in found) == sorted(
        (f, a, s) for f in ("square4", "line4") for a in ("joint", "greedy") for s in (0, 1))
    assert all(set(r) == {"formation", "seed", "dynamics", "assignment", "kernel", "result"} for r in found)
    assert {"converged", "iterations", "min_distance"} <= set(found[0]["result"])


def test_a_table_killed_halfway_resumes_to_the_uninterrupted_table(tmp_path, capsys, monkeypatch):
    code, uninterrupted = table(capsys, "--jobs", "1")
    out = tmp_path / "trials.jsonl"
    run_trial, ran = carbot.sim.trials.run_trial, []

    def killed_after_five(job, scenario):
        if len(ran) == 5:
            raise KeyboardInterrupt
        ran.append(job)
        return run_trial(job, scenario)

    monkeypatch.setattr(carbot.sim.trials, "run_trial", killed_after_five)
    assert table(capsys, "--jobs", "1", "--json-out", str(out)) == (130, [])
    monkeypatch.undo()
    assert len(records(out)) == 5
    text = out.read_text()
    out.write_text(text[:len(text) - 40])  # killed again, as it wrote the fifth record
    assert table(capsys, "--jobs", "1", "--json-out", str(out), "--resume") == (0, uninterrupted)
    found = records(out)  # the cut-off record ran again, and no trial twice
    assert len(found) == 8 == len({(r["formation"], r["assignment"], r["seed"]) for r in found})
    # once complete, resuming runs nothing and gives the same table again
    monkeypatch.setattr(carbot.sim.trials, "run_trial", killed_after_five)
    assert table(capsys, "--jobs", "1", "--json-out", str(out), "--resume") == (0, uninterrupted)


def test_resume_refuses_a_file_of_other_settings_or_not_results(tmp_path, capsys):
    out = tmp_path / "trials.jsonl"
    assert table(capsys, "--jobs", "1", "--json-out", str(out))[0] == 0
    code = main([*("30" if arg == "40" else arg for arg in TABLE), "--json-out", str(out), "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and "written with other settings (iterations)" in err and len(err.splitlines()) == 1
    lines = out.read_text().splitlines()
    out.write_text("\n".join([lines[0], "{not json", *lines[1:]]) + "\n")
    assert main([*TABLE, "--jobs", "1", "--json-out", str(out), "--resume"]) == 2
    assert f"{out}:2: not a JSON line" in capsys.readouterr().err


def test_a_results_file_tolerates_only_a_cut_off_last_line(tmp_path):
    path = tmp_path / "r.jsonl"
    job = Job.make("square4", 0, {"mode": "m"})
    path.write_text(json.dumps({"table": "t", "settings": {"n": 1}}) + "\n"
                    + json.dumps({**job.key(), "result": {"ok": True}}) + "\n" + '{"formation": "squ')
    found = ResultsFile(path, "t", {"n": 1}, resume=True)
    assert found.done == {job: {"ok": True}}
    with pytest.raises(UserError, match="not the results of other"):
        ResultsFile(path, "other", {"n": 1}, resume=True)
    assert ResultsFile(path, "t", {"n": 2}, resume=False).done == {}  # without --resume: written anew


@pytest.mark.parametrize("argv, message", [
    (["--resume"], "--resume needs --json-out FILE"),
    (["--jobs", "0"], "--jobs: expected a positive number"),
    (["--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--jobs and --scheduler: one or the other"),
])
def test_bad_trial_options_are_one_clear_line(capsys, argv, message):
    assert main([*TABLE, *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("module, argv, fix", [
    ("distributed", ["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler needs dask[distributed]"),
    ("tqdm", ["--progress", "bar"], "--progress bar needs tqdm"),
])
def test_without_the_cluster_extra_its_options_name_the_fix(capsys, monkeypatch, module, argv, fix):
    monkeypatch.setitem(sys.modules, module, None)  # `import module` fails as if it were not installed
    assert main([*TABLE, *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fix in err and "pip install 'carbot[cluster]'" in err


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_a_terminal_and_plain_lines_elsewhere():
    pytest.importorskip("tqdm")
    log = io.StringIO()
    progress = Progress(40, done=20, stream=log)
    for _ in range(20):
        progress.advance()
    progress.close()
    lines = log.getvalue().splitlines()
    assert lines[0] == "  20/40 trials already done" and lines[-1].startswith("  40/40 trials, ")
    assert "\r" not in log.getvalue() and "left" in lines[1] and len(lines) == 11  # a line every 2 trials
    terminal = Terminal()
    bar = Progress(4, stream=terminal)
    bar.advance()
    bar.close()
    assert bar.mode == "bar" and "\r" in terminal.getvalue() and "1/4" in terminal.getvalue()
    assert Progress(4, mode="off", stream=terminal).mode == "off"


@pytest.mark.slow  # a cluster of two worker processes starts in seconds
def test_a_dask_cluster_gives_the_local_table(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    small = ["--assignments", "joint"]  # 2 formations x 2 seeds
    code, local = table(capsys, *small, "--jobs", "1", "--json-out", str(tmp_path / "local.jsonl"))
    assert code == 0 and [r["trials"] for r in local] == [2, 2]
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        code, on_cluster = table(capsys, *small, "--scheduler", cluster.scheduler_address,
                                 "--json-out", str(tmp_path / "cluster.jsonl"))
    assert code == 0 and on_cluster == local
    # the same trials, each to the bit (in the order they finished)
    key = lambda r: (r["formation"], r["seed"])  # noqa: E731
    assert sorted(records(tmp_path / "cluster.jsonl"), key=key) == sorted(records(tmp_path / "local.jsonl"), key=key)
