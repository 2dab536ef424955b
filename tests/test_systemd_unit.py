"""systemd/carbot.service: systemd accepts it, it keeps its hardening, and carbot works inside its sandbox."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow  # real time, processes or the fakes' I/O

SYSTEMD_ANALYZE = shutil.which("systemd-analyze")
needs_systemd_analyze = pytest.mark.skipif(SYSTEMD_ANALYZE is None, reason="systemd-analyze is not installed")
MAX_EXPOSURE = 15  # `systemd-analyze security` reports 1.5 (systemd 252, Raspberry Pi OS Bookworm's)

# What nobody may drop without noticing: the service protocol and the sandbox.
REQUIRED = {
    "Type": ["notify"],
    "NotifyAccess": ["main"],
    "WatchdogSec": ["2"],
    "Restart": ["on-failure"],
    "User": ["carbot"],
    "DevicePolicy": ["closed"],
    "DeviceAllow": ["char-ttyUSB rw"],
    "NoNewPrivileges": ["yes"],
    "CapabilityBoundingSet": [""],
    "AmbientCapabilities": [""],
    "ProtectSystem": ["strict"],
    "ProtectHome": ["yes"],
    "PrivateTmp": ["yes"],
    "ProtectKernelTunables": ["yes"],
    "ProtectKernelModules": ["yes"],
    "ProtectKernelLogs": ["yes"],
    "ProtectControlGroups": ["yes"],
    "ProtectClock": ["yes"],
    "ProtectHostname": ["yes"],
    "ProtectProc": ["invisible"],
    "ProcSubset": ["pid"],
    "RestrictAddressFamilies": ["AF_UNIX AF_INET AF_INET6 AF_NETLINK"],
    "RestrictNamespaces": ["yes"],
    "LockPersonality": ["yes"],
    "MemoryDenyWriteExecute": ["yes"],
    "RestrictRealtime": ["yes"],
    "RestrictSUIDSGID": ["yes"],
    "SystemCallArchitectures": ["native"],
    "SystemCallFilter": ["@system-service", "~@privileged @resources"],
    "UMask": ["0077"],
    "StateDirectory": ["carbot"],
}


@pytest.fixture
def unit(root):
    return root / "systemd" / "carbot.service"


def service_section(path) -> dict[str, list[str]]:
    """Every value of each key of [Service], in order (a key may be given more than once)."""
    values: dict[str, list[str]] = {}
    section = None
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("["):
            section = line
        elif section == "[Service]":
            key, _, value = line.partition("=")
            values.setdefault(key.strip(), []).append(value.strip())
    return values


def test_the_unit_keeps_its_protocol_and_hardening(unit):
    service = service_section(unit)
    missing = {key: want for key, want in REQUIRED.items() if service.get(key) != want}
    assert not missing, f"changed or dropped in {unit.name}: {missing}"
    assert "PrivateDevices" not in service  # it would hide /dev/ttyUSB0 from carbot


def test_the_car_does_not_wait_for_the_network(unit):
    # it drives without one; docs/on-the-car.md says what that means for telemetry's scouting
    text = "\n".join(line for line in unit.read_text().splitlines() if not line.lstrip().startswith("#"))
    assert "network-online.target" not in text and "network.target" not in text


@needs_systemd_analyze
@pytest.mark.parametrize("name, program", [("carbot.service", "/opt/carbot/venv/bin/carbot"),
                                           ("pigpiod.service", "/usr/local/bin/pigpiod"),
                                           ("pigpiod-watchdog.service", "/bin/sh")])
def test_systemd_accepts_the_unit_without_a_word(root, tmp_path, name, program):
    unit = root / "systemd" / name
    # verify insists that ExecStart's program exists; the installed one is not here, so
    # a copy of the unit runs a program that is.
    copy = tmp_path / unit.name
    copy.write_text(unit.read_text().replace(program, shutil.which("true")))
    result = subprocess.run([SYSTEMD_ANALYZE, "verify", "--man=no", str(copy)],
                            capture_output=True, text=True, timeout=60)
    # verify exits 0 after "Unknown key ..., ignoring" too: any word about our unit is a fault.
    about_ours = [line for line in (result.stdout + result.stderr).splitlines() if unit.name in line]
    assert result.returncode == 0 and not about_ours, result.stdout + result.stderr


@needs_systemd_analyze
def test_the_exposure_score_does_not_grow(unit):
    result = subprocess.run([SYSTEMD_ANALYZE, "security", "--offline=yes", f"--threshold={MAX_EXPOSURE}",
                             "--no-pager", str(unit)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout.splitlines()[-1:] + result.stderr.splitlines()


# Applies the unit's system call filter (an allow list, EPERM for the rest), its
# RestrictAddressFamilies= (socket() for those families only) and MemoryDenyWriteExecute=
# (the kernel's PR_SET_MDWE), then execs the workload, as systemd does.
# Arguments: allowed calls, allowed address families, the workload.
SANDBOX = """
import ctypes, errno, os, socket, sys
libc = ctypes.CDLL(None, use_errno=True)
if libc.prctl(65, 1, 0, 0, 0) != 0:  # PR_SET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN (Linux >= 6.3)
    sys.exit(77)
try:
    seccomp = ctypes.CDLL("libseccomp.so.2")
except OSError:
    sys.exit(78)

class ArgCmp(ctypes.Structure):  # struct scmp_arg_cmp
    _fields_ = [("arg", ctypes.c_uint), ("op", ctypes.c_int), ("a", ctypes.c_uint64), ("b", ctypes.c_uint64)]

ALLOW, EQ = ctypes.c_uint32(0x7FFF0000), 4  # SCMP_ACT_ALLOW, SCMP_CMP_EQ
seccomp.seccomp_init.restype = ctypes.c_void_p
ctx = ctypes.c_void_p(seccomp.seccomp_init(ctypes.c_uint32(0x00050000 | errno.EPERM)))  # SCMP_ACT_ERRNO
for name in set(sys.argv[1].split()) - {"socket"}:
    nr = seccomp.seccomp_syscall_resolve_name(name.encode())
    if nr != -1:  # -1: no such call on this architecture
        assert seccomp.seccomp_rule_add(ctx, ALLOW, nr, 0) == 0, name
nr = seccomp.seccomp_syscall_resolve_name(b"socket")
for family in sys.argv[2].split():
    cmp = ArgCmp(0, EQ, getattr(socket, family), 0)
    assert seccomp.seccomp_rule_add_array(ctx, ALLOW, nr, 1, ctypes.byref(cmp)) == 0, family
assert seccomp.seccomp_load(ctx) == 0
os.execv(sys.executable, [sys.executable, "-c", sys.argv[3]])
"""

# What carbot does: its libraries, a serial port (a pty), TCP to localhost (pigpiod).
WORKLOAD = """
import ctypes, os, socket
libc = ctypes.CDLL(None, use_errno=True)
libc.mmap.restype = ctypes.c_void_p
assert libc.mmap(None, 4096, 7, 0x22, -1, 0) == ctypes.c_void_p(-1).value, "W+X memory was allowed"
for forbidden in [lambda: os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0)),  # @resources
                  lambda: socket.socket(socket.AF_PACKET, socket.SOCK_DGRAM).close()]:
    try:
        forbidden()
    except PermissionError:
        continue
    raise AssertionError("the sandbox is not in force")

import numpy, pigpio, rplidar, serial, yaml
from scipy.optimize import linear_sum_assignment
import carbot.formation
linear_sum_assignment(numpy.random.default_rng(0).random((50, 50)))
assert ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int)(lambda x: x + 1)(1) == 2  # a libffi closure

controller, device = os.openpty()
with serial.Serial(os.ttyname(device), 115200, timeout=1) as port:
    os.write(controller, b"scan")
    assert port.read(4) == b"scan"
with socket.create_server(("127.0.0.1", 0)) as server:
    with socket.create_connection(server.getsockname(), timeout=1):
        server.accept()[0].close()

import shutil, subprocess
if shutil.which("systemctl"):  # a frozen pigpiod's restart (carbot.drivers.pigpiod_restart) runs it
    subprocess.run(["systemctl", "--version"], check=True, capture_output=True, timeout=10)
"""

# Telemetry, when zenoh is installed: two peers find each other by scouting, as two cars do,
# and one hears the other; exit 3 if not. Scouting needs the interfaces' addresses (netlink).
ZENOH_PEERS_MEET = """
import importlib.util, json, sys, threading, time
if importlib.util.find_spec("zenoh") is None:
    sys.exit(0)
import zenoh

def peer():
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    return zenoh.open(config)

heard = threading.Event()
with peer() as a, peer() as b:
    b.declare_subscriber("carbot/test", lambda sample: heard.set())
    deadline = time.monotonic() + 3
    while not heard.is_set() and time.monotonic() < deadline:
        a.put("carbot/test", b"x")
        heard.wait(0.1)
sys.exit(0 if heard.is_set() else 3)
"""


def syscalls(group: str) -> set[str]:
    """The system calls in a systemd group such as @system-service, nested groups expanded."""
    listing = subprocess.run([SYSTEMD_ANALYZE, "syscall-filter", group], capture_output=True, text=True,
                             check=True, timeout=60).stdout.splitlines()[1:]
    names = {line.strip() for line in listing if line.strip() and not line.strip().startswith("#")}
    return set().union(*(syscalls(n) if n.startswith("@") else {n} for n in names))


@needs_systemd_analyze
def test_carbots_libraries_work_in_the_units_sandbox(unit, root):
    service = service_section(unit)
    allow, deny = service["SystemCallFilter"]
    allowed = set().union(*map(syscalls, allow.split())) - set().union(*map(syscalls, deny[1:].split()))
    (families,) = service["RestrictAddressFamilies"]
    child = subprocess.run([sys.executable, "-c", SANDBOX, " ".join(sorted(allowed)), families,
                            WORKLOAD + ZENOH_PEERS_MEET],
                           capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)}, timeout=60)
    if child.returncode in (77, 78):
        pytest.skip("needs PR_SET_MDWE (Linux >= 6.3)" if child.returncode == 77 else "needs libseccomp")
    if child.returncode == 3:
        outside = subprocess.run([sys.executable, "-c", ZENOH_PEERS_MEET], capture_output=True, timeout=60)
        if outside.returncode == 3:
            pytest.skip("zenoh peers do not find each other here even outside the sandbox (no multicast?)")
        pytest.fail("zenoh peers find each other, but not inside the sandbox")
    assert child.returncode == 0, child.stderr


def exec_start(path) -> str:
    """ExecStart= of a unit, its continuation lines joined and systemd's `$$` read as `$`."""
    text = path.read_text().replace("\\\n", " ")
    (line,) = [line for line in text.splitlines() if line.startswith("ExecStart=")]
    return line.removeprefix("ExecStart=").replace("$$", "$")


def test_the_pigpiod_watchdog_restarts_a_pigpiod_that_stops_answering(root, tmp_path):
    """systemd/pigpiod-watchdog.service's loop, with `pigs` and `systemctl` played by scripts: a
    pigpiod that answers is left alone; one that stops is restarted once, and then answers again."""
    state, restarts = tmp_path / "pigpiod", tmp_path / "restarts"
    state.write_text("answers")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "pigs").write_text(f'#!/bin/sh\ngrep -q answers {state} && exit 0\nexec sleep 5\n')
    (bin_dir / "systemctl").write_text(
        f'#!/bin/sh\ncase "$*" in\n  "-q is-active pigpiod.service") exit 0 ;;\n'
        f'  "restart pigpiod.service") echo restart >> {restarts}; echo answers > {state} ;;\n'
        f'  *) exit 1 ;;\nesac\n')
    for script in bin_dir.iterdir():
        script.chmod(0o755)
    program = exec_start(root / "systemd" / "pigpiod-watchdog.service").split(None, 2)
    assert program[:2] == ["/bin/sh", "-c"]
    loop = subprocess.Popen(["/bin/sh", "-c", program[2].strip("'")], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"})
    try:
        time.sleep(2.0)
        assert not restarts.exists(), "a pigpiod that answers was restarted"
        state.write_text("frozen")
        frozen = time.monotonic()
        deadline = frozen + 5.0
        while not restarts.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert restarts.exists(), "a frozen pigpiod was not restarted"
        assert time.monotonic() - frozen <= 2.5  # two unanswered probes, 0.5 s apart, each 0.5 s at most
        time.sleep(2.0)
        assert restarts.read_text() == "restart\n"  # once: the restarted one answers
    finally:
        loop.kill()
        loop.wait()
    assert "pigpiod does not answer: restarting it" in loop.stdout.read()
