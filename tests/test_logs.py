"""carbot.daemon.logs: the format follows whether stderr is journald's stream."""

from __future__ import annotations

import logging
import os
import re

import pytest

from carbot.daemon.logs import setup_logging

log = logging.getLogger("carbot.test")
TIMESTAMPED = re.compile(r"\d\d:\d\d:\d\d\.\d{3} [DIWEC] carbot\.test: ")


@pytest.fixture(autouse=True)
def restore_root_logger():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


@pytest.fixture
def stderr(tmp_path):
    with open(tmp_path / "stderr", "w+", buffering=1) as f:
        yield f


def journal_stream(f) -> str:
    st = os.fstat(f.fileno())
    return f"{st.st_dev}:{st.st_ino}"


def lines(f) -> list[str]:
    f.seek(0)
    return f.read().splitlines()


def test_under_journald_lines_carry_syslog_priorities_and_no_time(stderr):
    setup_logging(1, environ={"JOURNAL_STREAM": journal_stream(stderr)}, stream=stderr)
    log.debug("scan")
    log.info("ready")
    log.log(logging.INFO + 5, "formation reached")  # a custom level between INFO and WARNING
    log.warning("lidar lost")
    log.error("pigpiod gone")
    log.critical("stopping")
    assert lines(stderr) == [
        "<7>carbot.test: scan",
        "<6>carbot.test: ready",
        "<5>carbot.test: formation reached",
        "<4>carbot.test: lidar lost",
        "<3>carbot.test: pigpiod gone",
        "<2>carbot.test: stopping",
    ]


def test_under_journald_every_line_of_a_traceback_keeps_the_priority(stderr):
    setup_logging(0, environ={"JOURNAL_STREAM": journal_stream(stderr)}, stream=stderr)
    try:
        raise RuntimeError("boom")
    except RuntimeError:
        log.exception("control loop failed")
    out = lines(stderr)
    assert out[0] == "<3>carbot.test: control loop failed"
    assert out[-1] == "<3>RuntimeError: boom"
    assert len(out) > 2 and all(line.startswith("<3>") for line in out)


@pytest.mark.parametrize("environ", [{}, {"JOURNAL_STREAM": "1:2"}, {"JOURNAL_STREAM": "junk"}])
def test_elsewhere_lines_are_timestamped(stderr, environ):
    # "1:2" is some other stream: stderr was redirected after systemd started us
    setup_logging(0, environ=environ, stream=stderr)
    log.warning("lidar lost")
    (line,) = lines(stderr)
    assert TIMESTAMPED.match(line) and line.endswith(" W carbot.test: lidar lost")


@pytest.mark.parametrize("verbosity, shown", [(-1, ["W"]), (0, ["I", "W"]), (1, ["D", "I", "W"]), (3, ["D", "I", "W"])])
def test_verbosity_sets_the_level(stderr, verbosity, shown):
    setup_logging(verbosity, environ={}, stream=stderr)
    log.debug("d")
    log.info("i")
    log.warning("w")
    assert [line.split()[1] for line in lines(stderr)] == shown


def test_a_second_setup_replaces_the_first_and_keeps_other_handlers(stderr, tmp_path):
    other = logging.NullHandler()
    logging.getLogger().addHandler(other)
    with open(tmp_path / "first", "w+") as first:
        setup_logging(0, environ={}, stream=first)
        setup_logging(0, environ={"JOURNAL_STREAM": journal_stream(stderr)}, stream=stderr)
        log.info("once")
        assert lines(first) == []
    assert lines(stderr) == ["<6>carbot.test: once"]
    assert other in logging.getLogger().handlers
