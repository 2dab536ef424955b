"""The data carbot ships in the package (carbot/data): formations, scenes, simulation scenarios and
the commented configs, found through importlib.resources, so the same way from a wheel, an
editable install and a checkout.

A bare name (`square4`) is a shipped file; anything with a `/` or ending in `.yaml` / `.yml` is a
path, taken as given:

    formation_path("square4")            # .../carbot/data/formations/square4.yaml
    formation_path("mine/square4.yaml")  # Path("mine/square4.yaml"), if it is a file
    names("formations")                  # ['diamond4', 'line4', ...]
    default_config_text("carbot.yaml")   # the commented config, as `carbot config init` writes it
    foxglove_layout_path()               # the Foxglove app's layout for the swarm (docs/telemetry.md)
"""

from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from pathlib import Path

from carbot.config import ConfigError

KINDS = {"formations": "formation", "scenes": "scene", "sim": "scenario"}
CONFIGS = ("carbot.yaml", "telemetry.yaml")  # what `carbot config init` writes

_extracted = contextlib.ExitStack()  # files of a zipped install, extracted once for the process
atexit.register(_extracted.close)


def _data():
    return resources.files("carbot") / "data"


def _as_path(resource) -> Path:
    if isinstance(resource, Path):  # an install on a file system: every pip install, editable or not
        return resource
    return _extracted.enter_context(resources.as_file(resource))


def is_path(text: str | Path) -> bool:
    """A file path rather than the name of a shipped file."""
    text = str(text)
    return "/" in text or "\\" in text or text.endswith((".yaml", ".yml"))


def names(kind: str) -> list[str]:
    """The shipped names of one kind: "formations", "scenes" or "sim"."""
    folder = _data() / kind
    return sorted(entry.name.removesuffix(".yaml") for entry in folder.iterdir() if entry.name.endswith(".yaml"))


def shipped_path(kind: str, name: str | Path, source: str | None = None, key: str = "",
                 base: Path | None = None) -> Path:
    """The file a name or a path means (a relative path: in `base` first, if given, then in the
    working folder). None: a ConfigError naming `source` and `key` (default: the name itself),
    listing the known names."""
    what = KINDS[kind]
    if is_path(name):
        for path in ([base / name] if base is not None else []) + [Path(name)]:
            if path.is_file():
                return path
        problem = f"no such {what} file"
    else:
        resource = _data() / kind / f"{name}.yaml"
        if resource.is_file():
            return _as_path(resource)
        problem = f"not a shipped {what}"
    if source is not None:
        problem = f"{str(name)!r}: {problem}"
    known = ", ".join(names(kind))
    raise ConfigError(str(name) if source is None else source, key,
                      f"{problem} (known names: {known}; a file's path needs a '/' or ends in .yaml)")


def formation_path(name: str, source: str | None = None, key: str = "", base: Path | None = None) -> Path:
    return shipped_path("formations", name, source, key, base)


def scene_path(name: str, source: str | None = None, key: str = "") -> Path:
    return shipped_path("scenes", name, source, key)


def scenario_path(name: str, source: str | None = None, key: str = "") -> Path:
    return shipped_path("sim", name, source, key)


def all_files() -> list[str]:
    """Every shipped data file, relative to the package (carbot/data/...), for the wheel's check."""
    found = []

    def walk(folder, prefix):
        for entry in folder.iterdir():
            if entry.is_dir():
                walk(entry, f"{prefix}{entry.name}/")
            elif not entry.name.startswith("."):
                found.append(f"{prefix}{entry.name}")

    walk(_data(), "carbot/data/")
    return sorted(found)


def config_path(name: str) -> Path:
    """A commented config carbot ships: "carbot.yaml" (every setting of a car) or "telemetry.yaml"."""
    if name not in CONFIGS:
        raise ValueError(f"no shipped config {name!r} (known: {', '.join(CONFIGS)})")
    return _as_path(_data() / name)


def default_config_text(name: str) -> str:
    """The text of config_path(name), as `carbot config init` writes it."""
    return config_path(name).read_text(encoding="utf-8")


def foxglove_layout_path() -> Path:
    """The layout to import into the Foxglove app: the room, every car and scan in one 3D panel, the state log."""
    return _as_path(_data() / "foxglove-layout.json")
