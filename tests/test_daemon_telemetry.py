"""A dry-run daemon in its own process publishes every topic; a laptop session in this one reads them."""

import subprocess
import sys
import time

import jsonschema
import pytest
from zenoh_helpers import Inbox, free_endpoint, loopback, wait_until

from carbot.telemetry import codec
from carbot.telemetry.schemas import SCHEMAS
from carbot.telemetry.session import open_session

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

DAEMON_TOPICS = ("state", "scan", "perception", "pose", "view", "control", "health")
WINDOW_S = 4.0


def _samples(inbox):
    with inbox._lock:
        return list(inbox.samples)


def _count(inbox) -> dict[str, int]:
    keys = [key for key, _, _ in _samples(inbox)]
    return {t: sum(key.endswith(f"/{t}") for key in keys) for t in DAEMON_TOPICS}


def test_every_key_arrives_from_a_running_daemon_and_decodes(tmp_path):
    endpoint = free_endpoint()
    config = tmp_path / "carbot.yaml"
    config.write_text(f"car: car7\ndrive: {{throttle: {{arm_s: 0.2}}}}\n"
                      f"telemetry: {{enabled: true, multicast: false, listen: ['{endpoint}']}}\n")
    daemon = subprocess.Popen([sys.executable, "-m", "carbot.cli", "run", "--dry-run", "--config", str(config)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    laptop = open_session(loopback(connect=[endpoint]))
    try:
        inbox = Inbox(laptop)
        assert wait_until(lambda: inbox.keys() >= {f"carbot/car7/{t}" for t in DAEMON_TOPICS}, timeout=30)
        before = _count(inbox)
        time.sleep(WINDOW_S)
        after = _count(inbox)
        for key, encoding, payload in _samples(inbox):
            topic = key.rsplit("/", 1)[1]
            assert encoding == codec.encoding(topic)
            jsonschema.validate(codec.decode(topic, payload), SCHEMAS[topic])
        rate = {t: (after[t] - before[t]) / WINDOW_S for t in DAEMON_TOPICS}
        # every revolution, whether planned with or not: the scans' own numbers show none missing
        seqs = [codec.decode("scan", p)["seq"] for k, _, p in _samples(inbox) if k.endswith("/scan")]
        assert len(set(seqs)) >= 0.9 * (max(seqs) - min(seqs) + 1)
        # a perception and its pose every control cycle (a step, ~1.5 s, while driving), health at 1 Hz
        assert rate["perception"] >= 0.4 and rate["pose"] == rate["perception"]
        assert rate["scan"] > 2 * rate["perception"]
        assert 0.5 <= rate["health"] <= 1.5
    finally:
        laptop.close()
        daemon.terminate()
        out, err = daemon.communicate(timeout=10)
    assert daemon.returncode == 0, err[-2000:]
