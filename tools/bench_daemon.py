"""What one control cycle of the daemon costs: perception + plan + the step commanded, per mode.

    .venv/bin/python tools/bench_daemon.py [--modes stepwise,continuous] [--runs 3] [--scans 200]
        [--telemetry null|zenoh] [--clock virtual|real] [--cpu-limit 0.2] [--decisions FILE] [--warm-goal on|off]
        [--heap keep|default]
    .venv/bin/python tools/bench_daemon.py --hil    # scan end -> ESC pulse through the real clients

The real service of `carbot run --dry-run` (Service, Controller, the StepPlanner, the simulated
lidar and drive) in the dry run's room (lab6x5_square, formation square4: four cars, car a
driving, the three others in their places). Run k has the lidar noise of seed k and lasts
`--scans` control cycles; whenever the car has converged it is carried back to its start and drives
again, so that the plans near the goal (the landing search), the costly ones, come up often.

On the virtual clock (the default) time stands still while the cycle computes, so what is
timed is the cycle's own CPU cost, one car on the core, with no 156 ms revolution to wait for;
and the run is deterministic: the same code gives the same decisions, which `--decisions`
writes one a line and whose digest is printed (compare before and after a change).
`--clock real` runs on the real clock (a revolution takes its 156 ms) where the simulated
lidar's ray casting shares the loop; use it with `--telemetry zenoh`, whose sender thread
then runs between scans as on a car.

Timed with time.perf_counter, per cycle (a cycle starts when the controller takes the scan):
- perception: `perceive`, the heading tracker and the memory of cars;
- plan: the planner's `plan`;
- command: from the plan's end to the drive port called (drive_step in stepwise, steer or stop
  in continuous): the controller's bookkeeping, telemetry, logging; 0 when nothing is commanded;
- cycle: from taking the scan to the command (or to the plan's end when none), all of it;
- other: the cycle less the three parts (telemetry messages, the log, the controller's bookkeeping);
- cycle CPU: the same span in this thread's CPU time (time.thread_time), which other jobs on
  the machine's cores disturb less than the wall clock (it leaves out the time waiting for a core);
- page faults: the thread's minor page faults in the same span.
`--heap keep` (the default) sets malloc's thresholds as `carbot run` does (carbot/daemon/heap.py);
`--heap default` leaves glibc's, under which a cycle's big arrays fault their pages in afresh.
The simulated world's own work (ray casting, moving the cars) is not part of a cycle.

`--cpu-limit F` emulates a slower core: this tool runs itself again pinned to one CPU and
stopped for (1 - F) of every 10 ms (SIGSTOP/SIGCONT, as `cpulimit` does), so a cycle takes
~1/F of its time in wall-clock terms, in bursts of F x 10 ms. A Raspberry Pi 4's Cortex-A72
core is about 3-5x slower than one of this machine's: F = 0.2 is the 5x end.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import hashlib
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import carbot.daemon.controller as controller_module
from carbot.config import load
from carbot.daemon.config import DaemonConfig, load_config
from carbot.daemon.ports import ThreadedDrive
from carbot.daemon.service import Service
from carbot.drivers.lidar import Lidar
from carbot.drivers.servos import PigpioDrive
from carbot.fakes.hil import HilWorld
from carbot.sim import virtual_time
from carbot.sim.car import SimDrive, SimLidar
from carbot.sim.dryrun import load_world
from carbot.telemetry import NullTelemetry, open_telemetry
from carbot.world import load_scene

ARM_S = 0.2  # instead of a car's 2 s: arming is not part of a cycle
PARTS = ("cycle", "perception", "plan", "command", "other", "cycle CPU")
SLICE_S = 0.010  # --cpu-limit's period: the child runs F of every SLICE_S


@dataclasses.dataclass
class _Cycle:
    start: float
    cpu_start: float                # time.thread_time() then: this thread's CPU time, which sharing cores disturbs less
    perception: float = 0.0
    plan: float = 0.0
    planned: float | None = None    # perf_counter at the plan's end
    command: float | None = None    # s from the plan's end to the drive port called
    cpu: float = 0.0                # the thread's CPU seconds from taking the scan to the command
    faults_start: int = 0           # this thread's minor page faults then
    faults: int = 0                 # its minor page faults from taking the scan to the command


class Timings:
    """Per-cycle timings of one controller, gathered by wrapping what it calls."""

    def __init__(self):
        self.cycles: list[_Cycle] = []
        self.decisions: list[str] = []

    def parts(self) -> dict[str, np.ndarray]:
        done = [c for c in self.cycles if c.planned is not None]
        command = np.array([c.command or 0.0 for c in done])
        cycle = np.array([c.planned - c.start for c in done]) + command
        perception, plan = np.array([c.perception for c in done]), np.array([c.plan for c in done])
        return {"cycle": cycle, "perception": perception, "plan": plan, "command": command,
                "other": cycle - perception - plan - command, "cycle CPU": np.array([c.cpu for c in done])}


def _timed(timings: Timings, part: str, function):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            cycle = timings.cycles[-1]
            setattr(cycle, part, getattr(cycle, part) + time.perf_counter() - start)
    return wrapper


def instrument(service: Service, timings: Timings) -> None:
    """Wrap the controller's cycle, its perception and planner, and the drive port's commands."""
    controller = service.controller
    plan_cycle = controller._plan

    def _plan(scan, *args):
        timings.cycles.append(_Cycle(time.perf_counter(), time.thread_time(), faults_start=_faults()))
        cycle = plan_cycle(scan, *args)
        timings.cycles[-1].planned = time.perf_counter()
        timings.cycles[-1].cpu = time.thread_time() - timings.cycles[-1].cpu_start
        timings.cycles[-1].faults = _faults() - timings.cycles[-1].faults_start
        timings.decisions.append(_decision(cycle))
        return cycle

    controller._plan = _plan
    controller.tracker.update = _timed(timings, "perception", controller.tracker.update)
    controller.memory.update = _timed(timings, "perception", controller.memory.update)
    controller.planner.plan = _timed(timings, "plan", controller.planner.plan)
    drive = service.drive
    for name in ("drive_step", "steer", "stop"):
        original = getattr(drive, name)

        def command(*args, _original=original, **kwargs):
            cycle = timings.cycles[-1] if timings.cycles else None
            if cycle is not None and cycle.planned is not None and cycle.command is None:
                cycle.command = time.perf_counter() - cycle.planned
                cycle.cpu = time.thread_time() - cycle.cpu_start
                cycle.faults = _faults() - cycle.faults_start
            return _original(*args, **kwargs)

        setattr(drive, name, command)


def _faults() -> int:
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt


def _decision(cycle) -> str:
    """One cycle's outcome in exact terms (floats by repr): what before/after must agree on."""
    d = cycle.decision
    if d is None:
        return json.dumps([cycle.seen.status])
    step = None if d.step is None else [repr(d.step.steering), repr(d.step.distance)]
    return json.dumps([cycle.seen.status, d.kind, d.target, repr(d.cost), repr(d.predicted_cost), repr(d.speed),
                       step, d.reason])


def _perceive_timer(timings_of):
    """controller.perceive, timed into the cycle of whichever controller is planning."""
    perceive = controller_module.perceive

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return perceive(*args, **kwargs)
        finally:
            cycle = timings_of().cycles[-1]
            cycle.perception += time.perf_counter() - start
    return timed


def endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


async def one_run(mode: str, run: int, scans: int, telemetry: str, timings: Timings,
                  warm_goal: str | None = None) -> None:
    loaded = load_config(None)
    overrides = {"car": f"bench{run}", "drive": {"throttle": {"arm_s": ARM_S}}, "controller": {"mode": mode},
                 "dry_run": {"seed": run}}
    if warm_goal:  # only then: so that a tree from before the setting runs too (PYTHONPATH, below)
        overrides["controller"]["warm_goal"] = warm_goal == "on"
    if telemetry == "zenoh":  # a real publisher, listening on loopback; nobody subscribes
        overrides["telemetry"] = {"enabled": True, "multicast": False, "listen": [endpoint()], "connect": []}
    loaded = dataclasses.replace(loaded, config=load(DaemonConfig, overrides, source="<bench>"))
    world, car = load_world(loaded)
    cfg = loaded.config
    sink = open_telemetry(cfg.telemetry, cfg.car, None) if telemetry == "zenoh" else NullTelemetry()
    service = Service(loaded, SimLidar(world, car, cfg.lidar, cfg.dry_run.seed), SimDrive(world, car, cfg.drive),
                      sink, _Silent(), seed=cfg.dry_run.seed)
    instrument(service, timings)
    start = world.scene.pose(car)
    # Somebody carries the car back to its start once it is in its place, so it drives again.
    service.controller.listeners.append(lambda c: c.state == "converged" and world.place(car, start))
    await service.run(until=lambda c: len(timings.cycles) >= scans, signals=False)


def measure(mode: str, runs: int, scans: int, telemetry: str, clock: str, warm_goal: str | None = None) -> Timings:
    """Every run's cycles of one mode, in one Timings."""
    everything = Timings()
    current = [everything]
    controller_module.perceive = _perceive_timer(lambda: current[0])
    for run in range(runs):
        timings = current[0] = Timings()
        main = one_run(mode, run, scans, telemetry, timings, warm_goal)
        virtual_time.run(main) if clock == "virtual" else asyncio.run(main)
        everything.cycles += timings.cycles[:scans]
        everything.decisions += timings.decisions[:scans]
    return everything


def report(mode: str, timings: Timings, label: str) -> dict:
    parts = timings.parts()
    commanded = int(np.count_nonzero(parts["command"]))
    digest = hashlib.sha256("\n".join(timings.decisions).encode()).hexdigest()[:16]
    print(f"{mode} ({label}): {len(parts['cycle'])} cycles, {commanded} commanded; decisions digest {digest}")
    figures = {}
    for part in PARTS:
        values = 1000 * parts[part]
        median, p90, p99 = np.percentile(values, [50, 90, 99])
        figures[part] = {"median": median, "p90": p90, "p99": p99, "max": values.max()}
        print(f"  {part:10s} median {median:6.2f} ms  p90 {p90:6.2f}  p99 {p99:6.2f}  max {values.max():6.2f}")
    faults = np.array([c.faults for c in timings.cycles if c.planned is not None])
    print(f"  page faults a cycle: median {np.median(faults):.0f}, p99 {np.percentile(faults, 99):.0f}")
    figures["page faults"] = {"median": float(np.median(faults)), "p99": float(np.percentile(faults, 99))}
    return figures


def limited(fraction: float, argv: list[str]) -> int:
    """Run this tool again on one CPU, stopped for (1 - fraction) of every SLICE_S: a slower core."""
    child = subprocess.Popen([sys.executable, __file__, *argv])
    os.sched_setaffinity(child.pid, {min(os.sched_getaffinity(0))})
    running, stopped = fraction * SLICE_S, (1.0 - fraction) * SLICE_S
    try:
        while child.poll() is None:
            time.sleep(running)
            os.kill(child.pid, signal.SIGSTOP)
            time.sleep(stopped)
            os.kill(child.pid, signal.SIGCONT)
    except ProcessLookupError:
        pass
    finally:
        if child.poll() is None:
            os.kill(child.pid, signal.SIGCONT)
    return child.wait()


# ---- the HIL measurement: scan end -> the ESC's pulse, through the real clients ---------------------

async def hil_run(timeout: float) -> None:
    """One run to its place through the real rplidar and pigpio clients against a HilWorld car."""
    with tempfile.TemporaryDirectory() as tmp, HilWorld(load_scene("lab6x5_square")) as world:
        car = world.add_car("a", link=Path(tmp) / "rplidar")
        host, port = car.pigpio_address.split(":")
        loaded = load_config(None)
        cfg = load(DaemonConfig, {"car": "a", "lidar": {"port": car.port},
                                  "drive": {"host": host, "port": int(port), "throttle": {"arm_s": ARM_S}}},
                   source="<bench>")
        loaded = dataclasses.replace(loaded, config=cfg)
        service = Service(loaded, Lidar(cfg.lidar), ThreadedDrive(PigpioDrive(cfg.drive)), NullTelemetry(),
                          _Silent())
        commanded: list[tuple[float, float]] = []  # (scan end, drive_step called)
        original = service.drive.drive_step

        async def drive_step(angle: float, speed: float, duration: float) -> None:
            commanded.append((service.controller.last_cycle.scan.end, asyncio.get_running_loop().time()))
            await original(angle, speed, duration)

        service.drive.drive_step = drive_step
        controller = await asyncio.wait_for(service.run(until=lambda c: c.state == "converged", signals=False),
                                            timeout)
        esc = car.pigpiod.history(cfg.drive.throttle.gpio)
        neutral = cfg.drive.throttle.neutral_us
        # The first pulse off neutral either way after the call (a reversing step's is below it), if any.
        moved = [(end, next((c.t for c in esc if c.t >= called and c.width not in (0, neutral)), None))
                 for end, called in commanded]
        pulses = [t - end for end, t in moved if t is not None]
        latency = [latency for _, latency in controller.cycles]
        print(f"HIL: converged after {controller.steps} steps")
        for label, values in (("perceive + plan (Cycle.latency)", latency),
                              ("scan end -> drive_step called", [called - end for end, called in commanded]),
                              ("scan end -> ESC pulse in pigpiod", pulses)):
            ms = 1000 * np.asarray(values)
            print(f"  {label:34s} median {np.median(ms):6.1f} ms, 99th percentile {np.percentile(ms, 99):6.1f} ms, "
                  f"n={len(ms)}")


class _Silent:
    """No systemd here."""

    watchdog_interval = None

    def ready(self) -> None:
        pass

    def status(self, text: str) -> None:
        pass

    def stopping(self) -> None:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="stepwise,continuous", help="controller.mode(s), comma-separated")
    parser.add_argument("--runs", type=int, default=3, help="runs per mode (run k: lidar noise seed k)")
    parser.add_argument("--scans", type=int, default=200, help="control cycles per run")
    parser.add_argument("--telemetry", choices=("null", "zenoh"), default="null",
                        help="null: telemetry off; zenoh: a real zenoh publisher on loopback")
    parser.add_argument("--clock", choices=("virtual", "real"), default="virtual",
                        help="virtual: the cycle's CPU cost alone, deterministic; real: revolutions take their time")
    parser.add_argument("--cpu-limit", type=float, metavar="FRACTION",
                        help="emulate a slower core: run on one CPU for FRACTION of every 10 ms (0.2: 5x slower)")
    parser.add_argument("--decisions", type=Path, help="write every cycle's decision here, one a line")
    parser.add_argument("--json", type=Path, help="write the figures (ms) here")
    parser.add_argument("--warm-goal", choices=("on", "off"),
                        help="controller.warm_goal (default: the config's, on; off: the search from the car always)")
    parser.add_argument("--heap", choices=("keep", "default"), default="keep",
                        help="keep: malloc's thresholds as `carbot run` sets them (carbot/daemon/heap.py); "
                             "default: glibc's own")
    parser.add_argument("--label", default="", help=argparse.SUPPRESS)  # --cpu-limit's child says so
    parser.add_argument("--hil", action="store_true",
                        help="instead: one run to its place through the real clients against the fakes")
    args = parser.parse_args()
    if args.heap == "keep":  # as `carbot run` does (only then: a tree from before it runs too, PYTHONPATH)
        from carbot.daemon.heap import keep_heap
        keep_heap()
    if args.hil:
        asyncio.run(hil_run(120.0))
        return
    if args.cpu_limit is not None:
        if not 0.0 < args.cpu_limit <= 1.0:
            parser.error("--cpu-limit: a fraction in (0, 1]")
        argv = sys.argv[1:]
        k = argv.index("--cpu-limit")
        sys.exit(limited(args.cpu_limit, argv[:k] + argv[k + 2:] + ["--label", f"cpu-limit {args.cpu_limit:g}"]))
    label = f"{args.clock} clock, telemetry {args.telemetry}, heap {args.heap}"
    label += f", {args.label}" if args.label else ""
    figures, decisions = {}, []
    for mode in args.modes.split(","):
        timings = measure(mode, args.runs, args.scans, args.telemetry, args.clock, args.warm_goal)
        figures[mode] = report(mode, timings, label)
        decisions += [f"{mode} {line}" for line in timings.decisions]
    if args.decisions:
        args.decisions.write_text("\n".join(decisions) + "\n")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
