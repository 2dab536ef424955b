"""Record a dry run's telemetry, replay it: perception gives what the car published live."""

import json
import subprocess
import sys

import pytest
from zenoh_helpers import free_endpoint

from carbot.cli import main

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O


def test_record_then_replay_gives_the_live_perception(tmp_path, capsys):
    endpoint = free_endpoint()
    config = tmp_path / "carbot.yaml"
    config.write_text(f"car: car5\ndrive: {{throttle: {{arm_s: 0.2}}}}\n"
                      f"telemetry: {{enabled: true, multicast: false, listen: ['{endpoint}']}}\n")
    recording = tmp_path / "run.mcap"
    daemon = subprocess.Popen([sys.executable, "-m", "carbot.cli", "run", "--dry-run", "--config", str(config)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        subprocess.run([sys.executable, "-m", "carbot.cli", "record", str(recording), "--duration", "12",
                        "--connect", endpoint, "--no-multicast"], check=True, capture_output=True, timeout=60)
    finally:
        daemon.terminate()
        daemon.wait(timeout=10)
    assert main(["replay", str(recording), "--config", str(config), "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    replayed = [json.loads(line) for line in lines[:-1]]
    assert len(replayed) >= 3
    assert all(r["as_live"] and r["car"] == "car5" for r in replayed)
    # the scene's three other cars, in most scans (perception misses one now and then)
    assert sum(r["status"] == "ok" and len(r["neighbours"]) == 3 for r in replayed) >= len(replayed) / 2
    # every revolution is recorded; those the car planned with are replayed, the others counted
    assert lines[-1].startswith(f"carbot replay: {len(replayed)} scans, {len(replayed)} perceived as in the "
                                "live run (") and lines[-1].endswith(" revolutions the car did not plan with left out)")


def test_replay_of_a_file_that_is_not_a_recording_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not mcap at all")
    assert main(["replay", str(bad)]) == 2
    assert "not an MCAP recording" in capsys.readouterr().err
