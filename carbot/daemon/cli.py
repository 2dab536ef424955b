"""`carbot run` (the daemon, on a car or as a dry run), `carbot config check` and `carbot config init`."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import faulthandler
import logging
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path

from carbot import __version__
from carbot.errors import UserError

log = logging.getLogger("carbot.daemon")
DEFAULT_CONFIG = "/etc/carbot/carbot.yaml"
CONFIG_ENV = "CARBOT_CONFIG"


def register(sub) -> None:
    p = sub.add_parser("run", help="the daemon: lidar -> perception -> formation -> servos",
                       description="Run the car. With --dry-run, the same service drives a simulated car in a "
                                   "simulated room (no hardware needed) and ends once the car is in its place.")
    p.add_argument("--config", help=f"config file (default: ${CONFIG_ENV}, else {DEFAULT_CONFIG} if it exists, "
                                    "else the built-in defaults)")
    p.add_argument("--dry-run", action="store_true", help="simulated lidar and drive in the config's dry_run scene")
    p.add_argument("--fast", action="store_true", help="dry run on a simulated clock, as fast as the CPU allows")
    p.add_argument("--lidar", metavar="PORT", help="the lidar's serial port (overrides lidar.port)")
    p.add_argument("--pigpio", metavar="HOST:PORT", help="pigpiod's address (overrides drive.host and drive.port)")
    p.add_argument("--max-steps", type=int, default=200, help="dry run: stop after this many steps (default 200)")
    p.add_argument("--keep-running", action="store_true", help="dry run: go on after converging")
    p.add_argument("--plot", metavar="PNG", help="dry run: draw the run into this picture")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    p.set_defaults(run=run)

    config = sub.add_parser("config", help="check a config file, or write a commented one to start from",
                            description="carbot config check FILE: validate a config file and say what is wrong. "
                                        "carbot config init DIR: write the commented carbot.yaml and "
                                        "telemetry.yaml into DIR.")
    config_sub = config.add_subparsers(dest="action", required=True, metavar="ACTION")
    c = config_sub.add_parser("check", help="validate FILE and print the settings it gives")
    c.add_argument("file", nargs="?", help=f"default: what `carbot run` reads (${CONFIG_ENV}, else "
                                           f"{DEFAULT_CONFIG} if it exists, else the built-in defaults)")
    c.set_defaults(run=check_config)
    i = config_sub.add_parser("init", help="write the commented carbot.yaml and telemetry.yaml into DIR",
                              description="Write carbot.yaml (every setting of a car, with its default and a "
                                          "comment) and telemetry.yaml into DIR, created if missing; e.g. "
                                          "carbot config init /etc/carbot")
    i.add_argument("dir", metavar="DIR")
    i.add_argument("--force", action="store_true", help="replace files that exist")
    i.set_defaults(run=init_config)


def config_source(given: str | None, environ: Mapping[str, str] = os.environ,
                  default: str = DEFAULT_CONFIG) -> tuple[str | None, str]:
    """The config file `carbot run` reads (None: the built-in defaults), and why, for the first log line:
    --config, else $CARBOT_CONFIG, else the default file if it exists, else the built-in defaults."""
    if given:
        return given, f"config {given} (--config)"
    if environ.get(CONFIG_ENV):
        return environ[CONFIG_ENV], f"config {environ[CONFIG_ENV]} (${CONFIG_ENV})"
    if Path(default).is_file():
        return default, f"config {default} (the default file)"
    return None, f"config: the built-in defaults (no --config, no ${CONFIG_ENV}, no {default})"


def init_config(args: argparse.Namespace) -> int:
    from carbot.shipped import CONFIGS, default_config_text

    folder = Path(args.dir)
    targets = [folder / name for name in CONFIGS]
    there = [str(t) for t in targets if t.exists()]
    if there and not args.force:
        raise UserError(f"{', '.join(there)}: exists{'' if len(there) == 1 else ' (each)'}; "
                        f"--force replaces it, or choose another DIR")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for target in targets:
            text = default_config_text(target.name)
            if target.name == "carbot.yaml":  # the car's name stays its default, the hostname, until set
                text = re.sub(r"^car: ", "# car: ", text, count=1, flags=re.MULTILINE)
            target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{exc.filename or folder}: cannot write ({exc.strerror or exc})") from None
    print(f"wrote {', '.join(map(str, targets))}; edit, then: carbot config check {targets[0]}")
    return 0


def check_config(args: argparse.Namespace) -> int:
    from carbot import extras
    from carbot.daemon.config import load_config

    path, _ = config_source(args.file)
    loaded = load_config(path)
    cfg = loaded.config
    extras.check_config(cfg, loaded.source)
    print(f"{loaded.source}: ok")
    print(f"  car {cfg.car!r}, lidar {cfg.lidar.port}, pigpiod {cfg.drive.host or 'localhost'}:"
          f"{cfg.drive.port or 8888}, formation {loaded.formation.name} ({len(loaded.formation)} places), "
          f"{cfg.controller.mode} control, reverse {cfg.drive.throttle.reverse}")
    return 0


def run(args: argparse.Namespace) -> int:
    from carbot import extras
    from carbot.daemon.config import load_config
    from carbot.daemon.heap import keep_heap
    from carbot.daemon.logs import setup_logging

    setup_logging(args.verbose)
    faulthandler.enable()  # a watchdog's SIGABRT then leaves a traceback of where the loop hung
    keep_heap()  # a cycle's big arrays reuse the last one's pages, not faulted in afresh
    path, why = config_source(args.config)
    log.info("carbot %s, %s", __version__, why)
    loaded = _with_overrides(load_config(path), args)
    if args.fast and not args.dry_run:
        raise UserError("--fast needs --dry-run: a real car runs on the real clock")
    extras.check_config(loaded.config, loaded.source)
    if args.plot:
        extras.require("matplotlib", "--plot")
    try:
        return _dry_run(loaded, args) if args.dry_run else _on_the_car(loaded)
    except UserError:
        raise
    except Exception as exc:  # a bug: the car is already at neutral (the service's finally)
        log.error("carbot crashed: %s: %s", type(exc).__name__, exc, exc_info=args.verbose > 0)
        return 1


def _with_overrides(loaded, args):
    cfg = loaded.config
    lidar, drive = cfg.lidar, cfg.drive
    if args.lidar:
        lidar = dataclasses.replace(lidar, port=args.lidar)
    if args.pigpio:
        host, _, port = args.pigpio.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise UserError(f"--pigpio: expected HOST:PORT, e.g. localhost:8888, got {args.pigpio!r}")
        drive = dataclasses.replace(drive, host=host, port=int(port))
    return dataclasses.replace(loaded, config=dataclasses.replace(cfg, lidar=lidar, drive=drive))


def _on_the_car(loaded) -> int:
    from carbot.daemon.notify import Notifier
    from carbot.daemon.ports import ThreadedDrive
    from carbot.daemon.service import Service
    from carbot.drivers.lidar import Lidar
    from carbot.drivers.servos import PigpioDrive

    cfg = loaded.config
    log.info("carbot %s: lidar %s, pigpiod %s:%s, formation %s", cfg.car, cfg.lidar.port,
             cfg.drive.host or "localhost", cfg.drive.port or 8888, loaded.formation.name)
    telemetry = _telemetry(loaded, lambda command: service.on_command(command))
    service = Service(loaded, Lidar(cfg.lidar), ThreadedDrive(PigpioDrive(cfg.drive)), telemetry,
                      Notifier.from_environment())
    asyncio.run(service.run())
    return 0


def _telemetry(loaded, on_command):
    from carbot.telemetry import open_telemetry

    cfg = loaded.config
    return open_telemetry(cfg.telemetry, cfg.car, on_command, loaded.source)


def _dry_run(loaded, args) -> int:
    from carbot.daemon.notify import Notifier
    from carbot.sim import virtual_time
    from carbot.sim.dryrun import dry_run, load_world, plot, sim_service

    world, car = load_world(loaded)
    log.info("dry run: car %s in %s, formation %s", car, loaded.config.dry_run.scene, loaded.formation.name)
    fast = args.fast or not loaded.config.dry_run.realtime
    if fast and loaded.config.telemetry.enabled:
        raise UserError("--fast runs on a simulated clock; telemetry needs the real one (drop --fast)")
    telemetry = _telemetry(loaded, lambda command: service.on_command(command))
    service = sim_service(loaded, world, car, telemetry, Notifier.from_environment())
    main = dry_run(service, world, car, args.max_steps, args.keep_running, timeout=None)
    result = virtual_time.run(main) if fast else asyncio.run(main)
    print(result.summary(), flush=True)
    if args.plot:
        plot(world, car, loaded, result, args.plot)
        print(f"picture: {args.plot}", file=sys.stderr)
    stopped = result.state == "converged" or result.state.startswith("stopped by") or args.keep_running
    return 0 if stopped else 1
