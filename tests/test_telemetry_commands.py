"""Commands: only well-formed ones for this car become a Command; everything else is refused with a reason."""

from __future__ import annotations

import json
import logging

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from carbot.config import ConfigError, load
from carbot.formation.params import Params
from carbot.telemetry.commands import Command, CommandRefused, parse, receive

CAR = "car1"
LIMIT = 4096


def test_stop_for_this_car_or_every_car():
    assert parse("carbot/car1/cmd/stop", b"", CAR, LIMIT) == Command("stop")
    assert parse("carbot/*/cmd/stop", b"{}", CAR, LIMIT) == Command("stop")
    assert parse("carbot/car1/cmd/resume", b" ", CAR, LIMIT) == Command("resume")


def test_params_are_validated_and_carried_as_changes():
    command = parse("carbot/car1/cmd/params", b'{"alpha": 3, "tau": 0.2, "kernel": "paper"}', CAR, LIMIT)
    assert command == Command("params", (("alpha", 3.0), ("tau", 0.2), ("kernel", "paper")))
    assert isinstance(dict(command.params)["alpha"], float)


def test_apply_changes_only_the_named_parameters():
    current = Params(alpha=1.0, r_s=1.0, r_d=0.3)
    changed = Command("params", (("alpha", 2.5),)).apply(current)
    assert changed == Params(alpha=2.5, r_s=1.0, r_d=0.3)


def test_apply_checks_cross_field_rules_against_the_car_own_parameters():
    with pytest.raises(ConfigError, match="r_d"):
        Command("params", (("r_d", 0.9),)).apply(Params(r_s=0.8, r_d=0.3))


@pytest.mark.parametrize("key, payload, words", [
    ("carbot/car2/cmd/stop", b"", "addressed to 'car2'"),
    ("carbot/**", b"", "not carbot/<car>/cmd/<kind>"),
    ("carbot/car1/cmd/stop/now", b"", "not carbot/<car>/cmd/<kind>"),
    ("carbot/c*/cmd/stop", b"", "addressed to 'c*'"),
    ("carbot/car1/cmd/launch", b"", "unknown command 'launch'"),
    ("carbot/car1/cmd/stop", b'{"now": true}', "stop takes no body"),
    ("carbot/car1/cmd/params", b"{alpha: 2}", "not JSON"),
    ("carbot/car1/cmd/params", b"\xff\xfe", "not JSON"),
    ("carbot/car1/cmd/params", b"[1, 2]", "JSON object"),
    ("carbot/car1/cmd/params", b"{}", "JSON object"),
    ("carbot/car1/cmd/params", b'{"alpah": 2}', "params command: alpah: unknown key"),
    ("carbot/car1/cmd/params", b'{"alpha": -1}', "params command: alpha: expected a value > 0.0"),
    ("carbot/car1/cmd/params", b'{"alpha": "2"}', "params command: alpha: expected a number"),
    ("carbot/car1/cmd/params", b'{"alpha": NaN}', "expected a finite number"),
    ("carbot/car1/cmd/params", b'{"bins": 2.5}', "bins: expected an integer"),
    ("carbot/car1/cmd/params", b'{"r_d": 0.6}', "r_d (0.6) must be smaller than r_s (0.5)"),
    ("carbot/car1/cmd/params", b'{"alpha": 1}' + b" " * LIMIT, "more than 4096"),
    ("carbot/car1/cmd/params", b"[" * 2000 + b"]" * 2000, "not JSON (RecursionError)"),
])
def test_refusals_say_why(key, payload, words):
    with pytest.raises(CommandRefused) as err:
        parse(key, payload, CAR, LIMIT)
    assert words in str(err.value)


def test_receive_logs_the_refusal_and_returns_none(caplog):
    with caplog.at_level(logging.WARNING, logger="carbot.telemetry.commands"):
        assert receive("carbot/car1/cmd/params", b'{"alpha": 0}', CAR, LIMIT) is None
    assert "carbot/car1/cmd/params refused" in caplog.text and "alpha" in caplog.text


def _valid_params(body: bytes) -> bool:
    """The oracle, independent of parse: a JSON object of Params fields that load() accepts."""
    try:
        data = json.loads(body)
        if not isinstance(data, dict) or not data:
            return False
        load(Params, data)
        return True
    except (ValueError, RecursionError, ConfigError):
        return False


PARAM_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(),
                         st.text(max_size=8), st.lists(st.integers(), max_size=3))
PARAM_BODIES = st.dictionaries(st.sampled_from([*Params.__dataclass_fields__, "bogus"]), PARAM_VALUES,
                               max_size=4).map(lambda d: json.dumps(d).encode())
KINDS = st.sampled_from(["stop", "resume", "params", "launch", ""])


@settings(max_examples=400, deadline=None)
@given(kind=KINDS, car=st.sampled_from([CAR, "*", "car2", "**"]),
       body=st.one_of(st.binary(max_size=200), PARAM_BODIES))
def test_fuzz_no_payload_crashes_and_only_valid_ones_yield_a_command(kind, car, body):
    key = f"carbot/{car}/cmd/{kind}"
    command = receive(key, body, CAR, LIMIT)
    if command is None:
        return
    assert car in (CAR, "*")
    if kind == "params":
        assert command.kind == "params" and _valid_params(body)
        assert dict(command.params).keys() == json.loads(body).keys()
    else:
        assert command == Command(kind) and body.strip() in (b"", b"{}")
