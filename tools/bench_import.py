"""Import time of `carbot run`: what the daemon pays before its loop starts, median of fresh processes.

    python tools/bench_import.py [--runs 9] [--top 12]

Each run is a fresh interpreter that times its own imports, in CPU seconds and on the wall clock
(around them: the interpreter's own start is not counted; it is printed apart), for three entries:
- carbot run: the `carbot` parser (every subcommand registers itself) and the modules `carbot run`
  imports on a car (carbot/daemon/cli.py: run and _on_the_car), as a car starts the daemon;
- the daemon alone: those modules without the parser, the floor the CLI could reach;
- the parser: what every carbot command pays before it does anything.
Then where the time of `carbot run` goes, per package (python -X importtime), and the modules on its
path that the daemon does not use (tests/test_core_imports.py keeps that list empty).

The CPU time is the figure to compare on a shared machine: the wall clock also counts the time
the process waited for a core.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys

PARSER = "import carbot.cli; carbot.cli.build_parser()"
# What `carbot run` imports on a car, besides the parser (carbot/daemon/cli.py: run and _on_the_car).
DAEMON = ("import carbot.extras, carbot.daemon.config, carbot.daemon.logs, carbot.daemon.notify, "
          "carbot.daemon.ports, carbot.daemon.service, carbot.drivers.lidar, carbot.drivers.servos, "
          "carbot.telemetry")
RUN = f"{PARSER}; {DAEMON}"
ENTRIES = {"carbot run": RUN, "the daemon alone": DAEMON, "the parser": PARSER}

# What the daemon never uses (with telemetry off): plots, tables and their pools, the laptop's tools, the
# simulators, the scipy it does not call. (The subcommands' cli modules are on the path, each a few
# imports of the standard library: the parser registers them all.)
NOT_ON_THE_CAR = ("matplotlib", "dask", "distributed", "tqdm", "rich", "mcap", "jsonschema", "zenoh",
                  "multiprocessing", "concurrent.futures.process", "carbot.trials.run", "carbot.sim.points",
                  "carbot.sim.car", "carbot.sim.dryrun", "carbot.sim.trials", "carbot.swarm.run", "carbot.world",
                  "carbot.fakes.hil", "carbot.fakes.rplidar", "carbot.fakes.pigpiod", "carbot.monitor.fleet",
                  "scipy.interpolate", "scipy.stats", "scipy.signal", "scipy.ndimage")

TIMED = """
import sys, time
started, cpu = time.perf_counter(), time.process_time()
exec(sys.argv[1])
print(time.perf_counter() - started, time.process_time() - cpu)
"""

LISTED = """
import sys
exec(sys.argv[1])
names = sys.argv[2].split(",")
print("\\n".join(sorted(m for m in sys.modules if any(m == n or m.startswith(n + ".") for n in names))))
"""


def seconds(code: str) -> tuple[float, float]:
    """The wall-clock and the CPU seconds a fresh interpreter takes to run `code`."""
    done = subprocess.run([sys.executable, "-c", TIMED, code], capture_output=True, text=True, check=True)
    wall, cpu = map(float, done.stdout.split())
    return wall, cpu


def unused_on_the_car(code: str = RUN) -> list[str]:
    """The modules of NOT_ON_THE_CAR that `code` imports."""
    done = subprocess.run([sys.executable, "-c", LISTED, code, ",".join(NOT_ON_THE_CAR)], capture_output=True,
                          text=True, check=True)
    return done.stdout.split()


def by_package(code: str) -> list[tuple[int, str]]:
    """python -X importtime's own times of `code`'s imports, summed per top-level package, largest first
    (all of scipy's is scipy.optimize's: the planner's one scipy import, linear_sum_assignment)."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True,
                          check=True)
    totals: dict[str, int] = {}
    for line in done.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            module = parts[2].strip()
            package = module.split(".")[0]
            totals[package] = totals.get(package, 0) + int(parts[0].split(":")[1])
    return sorted(((us, name) for name, us in totals.items()), reverse=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9, help="fresh processes per entry (default 9)")
    parser.add_argument("--top", type=int, default=12, help="packages to list (default 12)")
    args = parser.parse_args()
    seconds(RUN)  # the disk cache warm, as on a car that has booted
    bare = statistics.median(_wall("pass") for _ in range(args.runs))
    print(f"python {sys.version.split()[0]}, median of {args.runs} fresh processes "
          f"(the interpreter's own start, apart: {1000 * bare:.0f} ms)")
    for name, code in ENTRIES.items():
        walls, cpus = zip(*(seconds(code) for _ in range(args.runs)))
        print(f"  {name:17s} {1000 * statistics.median(cpus):6.0f} ms of CPU (min {1000 * min(cpus):.0f}), "
              f"{1000 * statistics.median(walls):6.0f} ms of wall clock (min {1000 * min(walls):.0f})")
    packages = by_package(RUN)
    total = sum(us for us, _ in packages)
    print(f"carbot run by package (python -X importtime, one run, {total / 1000:.0f} ms in all):")
    for microseconds, package in packages[:args.top]:
        print(f"  {microseconds / 1000:7.1f} ms  {100 * microseconds / total:4.1f} %  {package}")
    unused = unused_on_the_car()
    print(f"modules on its path the daemon does not use: {', '.join(unused) if unused else 'none'}")


def _wall(code: str) -> float:
    import time

    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - started


if __name__ == "__main__":
    main()
