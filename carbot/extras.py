"""Optional dependencies: which of carbot's extras installs each, and one clear error when one is missing.

A setting or a flag that needs an optional package checks for it before anything starts (not when
the package is first used, minutes into a run), and a missing one is a UserError: one line naming
the setting and the `pip install 'carbot[EXTRA]'` that fixes it, exit 2. No module on a path a
setting can switch on imports an optional package at its top level (tests/test_extras.py).
"""

from __future__ import annotations

import importlib

from carbot.errors import UserError

# import name -> (distribution, the extra of carbot that brings it)
OPTIONAL = {
    "zenoh": ("eclipse-zenoh", "telemetry"),
    "matplotlib": ("matplotlib", "plot"),
    "mcap": ("mcap", "monitor"),
    "jsonschema": ("jsonschema", "monitor"),
    "distributed": ("dask[distributed]", "cluster"),
    "tqdm": ("tqdm", "cluster"),
    "foxglove": ("foxglove-sdk", "monitor"),
}


def require(module: str, needed_by: str) -> None:
    """Import `module` (an OPTIONAL one), or raise a UserError: what needs it, and the install that fixes it."""
    distribution, extra = OPTIONAL[module]
    try:
        importlib.import_module(module)
    except ImportError:
        raise UserError(f"{needed_by} needs {distribution}, which is not installed: "
                        f"pip install 'carbot[{extra}]'") from None


def config_needs(config) -> list[tuple[str, str]]:
    """(setting, module) for every optional module a car's settings (a DaemonConfig) switch on."""
    return [("telemetry.enabled: true", "zenoh")] if config.telemetry.enabled else []


def check_config(config, source: str) -> None:
    """Every optional module the config needs, or a UserError naming the file, the setting and the fix."""
    for setting, module in config_needs(config):
        require(module, f"{source}: {setting}")
