"""The core imports without the hardware's libraries: rplidar, pyserial and pigpio are the drivers' alone;
and `carbot run` imports nothing the daemon does not use (plots, tables, the simulators).

Each import runs in a child whose imports of those packages are blocked (`sys.modules[name] = None`:
`import name` raises ImportError as if it were not installed), the rest of the venv as it is.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import bench_import  # noqa: E402  (tools/: the entry `carbot run` imports, measured there)

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

HARDWARE = ("rplidar", "serial", "pigpio")

CORE = ("carbot.planner", "carbot.perception", "carbot.formation", "carbot.daemon.controller", "carbot.daemon.config",
        "carbot.sensors", "carbot.drive_config", "carbot.kinematics", "carbot.sim.car", "carbot.sim.dryrun")

CHILD = """
import importlib, sys
for name in sys.argv[1].split(","):
    sys.modules[name] = None
importlib.import_module(sys.argv[2])
print("imported", sorted(m for m in sys.modules if m.split(".")[0] in sys.argv[1].split(",") and sys.modules[m]))
"""


def import_without(blocked: tuple[str, ...], module: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CHILD, ",".join(blocked), module], capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("module", CORE)
def test_the_core_imports_with_the_hardware_libraries_blocked(module):
    done = import_without(HARDWARE, module)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "imported []"


def test_the_drivers_do_need_them():
    # The block is real: the lidar driver cannot be imported without rplidar.
    done = import_without(HARDWARE, "carbot.drivers.lidar")
    assert done.returncode != 0 and "import of rplidar halted" in done.stderr


def test_carbot_run_imports_nothing_the_daemon_does_not_use():
    # matplotlib, dask, tqdm, the simulators...: seconds of a Pi's start for nothing (tools/bench_import.py)
    assert bench_import.unused_on_the_car() == []


def test_the_check_sees_an_unused_import():
    found = bench_import.unused_on_the_car(f"{bench_import.RUN}; import carbot.trials.run")
    assert "carbot.trials.run" in found and "multiprocessing" in found
