"""TelemetryConfig: validation like every carbot config, and the zenoh config it maps to (a pure function)."""

from __future__ import annotations

import pytest

from carbot.config import ConfigError, load
from carbot.telemetry.config import TelemetryConfig, read_password, zenoh_config

AUTH = {"user": "car1", "password": "s3cret", "dictionary_file": "/etc/carbot/peers.txt"}


def test_defaults_are_off_and_peer_mode_listening_on_7447():
    config = TelemetryConfig()
    assert not config.enabled and not config.commands.enabled
    assert zenoh_config(config, None) == {
        "mode": "peer",
        "connect": {"endpoints": []},
        "listen": {"endpoints": ["tcp/[::]:7447"]},
        "scouting": {"multicast": {"enabled": True}},
    }


def test_endpoints_scouting_and_auth_map_to_zenoh_keys():
    config = load(TelemetryConfig, {"enabled": True, "connect": ["tcp/192.168.1.20:7447"],
                                    "listen": ["tcp/0.0.0.0:7450"], "multicast": False, "auth": AUTH})
    zc = zenoh_config(config, "s3cret")
    assert zc["connect"] == {"endpoints": ["tcp/192.168.1.20:7447"]}
    assert zc["listen"] == {"endpoints": ["tcp/0.0.0.0:7450"]}
    assert zc["scouting"]["multicast"]["enabled"] is False
    assert zc["transport"]["auth"]["usrpwd"] == {"user": "car1", "password": "s3cret",
                                                 "dictionary_file": "/etc/carbot/peers.txt"}


def test_client_mode_has_no_listen_section():
    config = load(TelemetryConfig, {"mode": "client", "listen": [], "connect": ["tcp/10.0.0.1:7447"]})
    zc = zenoh_config(config, None)
    assert zc["mode"] == "client" and "listen" not in zc


def test_tls_paths_map_to_zenoh_link_tls():
    config = load(TelemetryConfig, {"connect": ["tls/laptop:7447"],
                                    "tls": {"root_ca": "ca.pem", "cert": "car.pem", "key": "car.key"}})
    assert zenoh_config(config, None)["transport"]["link"]["tls"] == {
        "enable_mtls": True, "root_ca_certificate": "ca.pem",
        "listen_certificate": "car.pem", "listen_private_key": "car.key",
        "connect_certificate": "car.pem", "connect_private_key": "car.key"}


@pytest.mark.parametrize("data, key, words", [
    ({"commands": {"enabled": True}}, "(top level)", "needs auth"),
    ({"auth": {"user": "car1", "password": "x"}}, "auth", "dictionary_file"),
    ({"auth": {**AUTH, "password_file": "pw"}}, "auth", "exactly one of password or password_file"),
    ({"tls": {"cert": "car.pem"}}, "tls", "cert and key go together"),
    ({"mode": "client"}, "(top level)", "does not listen"),
    ({"mode": "router"}, "mode", "expected one of"),
    ({"queue": 0}, "queue", ">= 1"),
    ({"connect": "tcp/1.2.3.4:7447"}, "connect", "expected a list"),
    ({"commands": {"enabled": True, "bogus": 1}}, "commands.bogus", "unknown key"),
])
def test_mistakes_are_config_errors_naming_file_and_key(data, key, words):
    with pytest.raises(ConfigError) as err:
        load(TelemetryConfig, data, source="car1.yaml")
    assert err.value.source == "car1.yaml" and err.value.key == key
    assert words in err.value.message


def test_commands_with_auth_are_accepted():
    config = load(TelemetryConfig, {"auth": AUTH, "commands": {"enabled": True}})
    assert config.commands.enabled and config.auth.enabled


def test_password_file_is_read_once_first_line(tmp_path):
    (tmp_path / "pw").write_text("from-file\nignored\n")
    config = load(TelemetryConfig, {"auth": {**AUTH, "password": "", "password_file": str(tmp_path / "pw")}})
    assert read_password(config.auth) == "from-file"
    assert read_password(TelemetryConfig().auth) is None


def test_missing_password_file_is_a_config_error(tmp_path):
    config = load(TelemetryConfig, {"auth": {**AUTH, "password": "", "password_file": str(tmp_path / "none")}})
    with pytest.raises(ConfigError) as err:
        read_password(config.auth, "car1.yaml")
    assert err.value.key == "auth.password_file"
