"""Optional dependencies: a setting or flag that needs a missing one is one line naming it and the fix, exit 2.

Each command runs in a child whose import of the package is blocked (`sys.modules[name] = None`, so
`import name` raises ImportError as if it were not installed), the rest of the venv as it is.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import carbot
from carbot.extras import OPTIONAL

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

BLOCKED_RUN = """
import sys
for name in sys.argv[1].split(","):
    sys.modules[name] = None
from carbot.cli import main
sys.exit(main(sys.argv[2:]))
"""


def carbot_without(blocked: str, *argv: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCKED_RUN, blocked, *argv], capture_output=True, text=True,
                          timeout=120, cwd=cwd, env={k: v for k, v in os.environ.items() if k != "CARBOT_CONFIG"})


def one_line(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if ": error: " in line]
    assert len(lines) == 1, done.stderr
    return lines[0]


@pytest.fixture
def telemetry_on(tmp_path):
    path = tmp_path / "car.yaml"
    path.write_text("telemetry:\n  enabled: true\n")
    return path


def test_config_check_names_the_setting_and_the_fix_without_zenoh(telemetry_on):
    line = one_line(carbot_without("zenoh", "config", "check", str(telemetry_on)))
    assert f"{telemetry_on}: telemetry.enabled: true needs eclipse-zenoh" in line
    assert "pip install 'carbot[telemetry]'" in line


def test_the_daemon_refuses_to_start_without_zenoh(telemetry_on):
    for argv in (["run", "--config", str(telemetry_on)], ["run", "--dry-run", "--config", str(telemetry_on)]):
        line = one_line(carbot_without("zenoh", *argv))
        assert "telemetry.enabled: true needs eclipse-zenoh" in line and "carbot[telemetry]" in line


def test_without_zenoh_a_config_without_telemetry_is_fine(tmp_path):
    done = carbot_without("zenoh", "run", "--dry-run", "--fast", cwd=tmp_path)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("argv", [["run", "--dry-run", "--fast", "--plot", "x.png"],
                                  ["sim", "--formation", "square4", "--plot", "x.png"],
                                  ["swarm", "--formation", "square4", "--plot", "x.png"]], ids=lambda a: a[0])
def test_plot_without_matplotlib_stops_before_running(tmp_path, argv):
    line = one_line(carbot_without("matplotlib", *argv, cwd=tmp_path))
    assert "--plot needs matplotlib" in line and "pip install 'carbot[plot]'" in line
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("blocked, argv, fix", [
    ("mcap", ["record", "out.mcap", "--duration", "0.1"], "carbot record needs mcap"),
    ("zenoh", ["record", "out.mcap", "--duration", "0.1"], "carbot record needs eclipse-zenoh"),
    ("jsonschema", ["monitor", "--text", "--duration", "0.1"], "carbot monitor needs jsonschema"),
    ("mcap", ["replay", "in.mcap"], "carbot replay needs mcap"),
    ("foxglove", ["record", "out.mcap", "--duration", "0.1"], "carbot record needs foxglove-sdk"),
    ("foxglove", ["monitor", "--foxglove", "--duration", "0.1"], "carbot monitor --foxglove needs foxglove-sdk"),
])
def test_laptop_commands_name_their_extra(tmp_path, blocked, argv, fix):
    line = one_line(carbot_without(blocked, *argv, cwd=tmp_path))
    assert fix in line and "pip install 'carbot[" in line


def _top_level_imports(path: Path) -> set[str]:
    """Packages imported by a module's own top-level statements (not inside functions or classes)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


# Laptop-only modules, imported only by `carbot monitor` and `carbot record` after extras.require: no
# setting reaches them.
LAPTOP_ONLY = {"carbot/monitor/fleet.py", "carbot/monitor/foxglove_live.py", "carbot/telemetry/valid.py",
               "carbot/telemetry/foxglove_scene.py"}


def test_no_module_imports_an_optional_package_at_its_top_level():
    package = Path(carbot.__file__).parent
    offenders = {}
    for path in sorted(package.rglob("*.py")):
        name = path.relative_to(package.parent).as_posix()
        optional = _top_level_imports(path) & set(OPTIONAL)
        if optional and name not in LAPTOP_ONLY:
            offenders[name] = sorted(optional)
    assert offenders == {}
